// Per-frame inference time of the shipped pose model (public/models/<model>.onnx) in
// onnxruntime-web's wasm backend under Node, its state fed back each call, as the worker
// runs it: calls of 1 frame (a live step with one new frame) and of 8 (a step's batch,
// or re-processing a recording in chunks). The input is a fixed frame (T-pose
// orientations, gravity-free): the time does not depend on the values.
// Prints one JSON line: {"model", "frames", "median_ms" (1-frame calls), "p95_ms",
// "batch8_ms_per_frame", "threads"}.
import { readFileSync } from 'node:fs';
import { performance } from 'node:perf_hooks';
import * as ort from 'onnxruntime-web';

const model = process.argv[2] ?? 'uip';
const frames = Number(process.argv[3] ?? 2000);
const threads = Number(process.argv[4] ?? 1);
const base = new URL(`../../public/models/${model}`, import.meta.url);
const sidecar = JSON.parse(readFileSync(new URL(`${base}.json`)));
ort.env.wasm.numThreads = threads;
const session = await ort.InferenceSession.create(readFileSync(new URL(`${base}.onnx`)), {
  executionProviders: ['wasm'],
  graphOptimizationLevel: 'all',
});
const x = new Float32Array(87);
for (let s = 0; s < 6; s++) for (let k = 0; k < 3; k++) x[18 + 9 * s + 4 * k] = 1; // identity orientations
for (let p = 0; p < 15; p++) x[72 + p] = 0.5 + 0.03 * p;
const zeros = () => Object.fromEntries(sidecar.state.map((s) => [s.name, new ort.Tensor('float32', new Float32Array(s.shape.reduce((a, b) => a * b)), s.shape)]));
/** Times calls of `n` frames; returns per-call times (ms) after a warm-up. */
async function time(n, calls) {
  const input = new ort.Tensor('float32', Float32Array.from({ length: 87 * n }, (_, i) => x[i % 87]), [1, n, 87]);
  let state = zeros();
  const times = [];
  for (let i = 0; i < calls + 50; i++) {
    const t0 = performance.now();
    const out = await session.run({ model_input: input, ...state });
    const dt = performance.now() - t0;
    state = Object.fromEntries(sidecar.state.map((s) => [s.name, out[s.output]]));
    if (i >= 50) times.push(dt); // first calls warm the allocator
  }
  return times.sort((a, b) => a - b);
}
const q = (times, f) => times[Math.min(times.length - 1, Math.floor(f * times.length))];
const single = await time(1, frames);
const batch = await time(8, Math.ceil(frames / 8));
console.log(JSON.stringify({
  model, frames, median_ms: +q(single, 0.5).toFixed(3), p95_ms: +q(single, 0.95).toFixed(3),
  batch8_ms_per_frame: +(q(batch, 0.5) / 8).toFixed(3), threads, params: sidecar.params,
}));
