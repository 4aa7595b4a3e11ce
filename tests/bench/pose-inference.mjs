// Per-frame inference time of the shipped pose model (public/models/<model>.onnx) in
// onnxruntime-web's wasm backend under Node, one frame at a time with its state fed
// back, as the worker runs it. Input: the model input of the demo stream's frames is not
// needed for timing; a fixed realistic frame (T-pose orientations, gravity-free) is used.
// Prints one JSON line: {"model", "frames", "median_ms", "p95_ms", "threads"}.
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
const input = new ort.Tensor('float32', x, [1, 87]);
let state = Object.fromEntries(sidecar.state.map((s) => [s.name, new ort.Tensor('float32', new Float32Array(s.shape.reduce((a, b) => a * b)), s.shape)]));
const times = [];
for (let i = 0; i < frames + 50; i++) {
  const t0 = performance.now();
  const out = await session.run({ model_input: input, ...state });
  const dt = performance.now() - t0;
  state = Object.fromEntries(sidecar.state.map((s) => [s.name, out[s.output]]));
  if (i >= 50) times.push(dt); // first frames warm the allocator
}
times.sort((a, b) => a - b);
const q = (f) => times[Math.min(times.length - 1, Math.floor(f * times.length))];
console.log(JSON.stringify({ model, frames, median_ms: +q(0.5).toFixed(3), p95_ms: +q(0.95).toFixed(3), threads, params: sidecar.params }));
