// The shipped pose model (public/models/uip.onnx) through the worker's pipeline API with
// real parts: the wasm fusion core on the demo stream, calibrated on its T-pose as the
// app does, and onnxruntime-web (its Node build of the same wasm backend). The worker
// runs each step's frames in one model call; the model is causal, so the poses must not
// depend on how the stream is split into steps.
import { readFileSync } from 'node:fs';
import { gunzipSync } from 'node:zlib';
import * as ort from 'onnxruntime-web';
import { beforeAll, describe, expect, it } from 'vitest';
import init, * as wasm from '../../web/src/wasm/pkg/uip_wasm.js';
import type { CoreModule } from '../../web/src/features/live-capture/worker/core';
import { createPipelineApi } from '../../web/src/features/live-capture/worker/pipeline';
import { packBatch } from '../../web/src/features/live-capture/shared/batch';
import { layoutRange } from '../../web/src/features/live-capture/shared/pipeline-config';
import { PoseModel } from '../../web/src/features/pose/worker/pose-model';
import { checkSidecar } from '../../web/src/features/pose/shared/pose-layout';

const PUBLIC = new URL('../../public/', import.meta.url);
const demo = JSON.parse(readFileSync(new URL('demo/index.json', PUBLIC), 'utf8')).streams[0];
const raw = gunzipSync(readFileSync(new URL(`demo/${demo.file}`, PUBLIC)));

beforeAll(async () => {
  await init({ module_or_path: readFileSync(new URL('../../web/src/wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) });
  ort.env.wasm.numThreads = 1;
});

const loadModel = async () => {
  const sidecar = checkSidecar(JSON.parse(readFileSync(new URL('models/uip.json', PUBLIC), 'utf8')), 'models/uip.json');
  return PoseModel.fromBytes(ort as never, readFileSync(new URL('models/uip.onnx', PUBLIC)), sidecar);
};

/** The demo stream through a fresh pipeline in steps of `perStep` notifications. */
async function run(perStep: number) {
  const api = createPipelineApi(async () => wasm as unknown as CoreModule, () => loadModel());
  const opened = await api.open({ model_rate_hz: 60, body_height_m: demo.height_m }, { poseModelUrl: 'models/uip' });
  const records = wasm.parseRawStream(raw, false);
  const n = records.length;
  const lengths = records.lengths();
  const times = records.timesUs();
  const bytes = records.bytes();
  const [a, b] = demo.calibration.still_s.map((s: number) => (Number(times[0]) / 1000 + s * 1000));
  const frames: Float32Array[] = [];
  let calibrated = false;
  let offset = 0;
  // Steps end where the calibration runs, so both step sizes calibrate at the same frame.
  let cut = 0;
  while (cut < n && Number(times[cut]) / 1000 <= b + 50) cut++;
  for (let i = 0; i < n; ) {
    const end = Math.min(n, i + perStep, i < cut ? cut : n);
    const notes = [];
    for (let k = i; k < end; k++) {
      notes.push({ bytes: bytes.subarray(offset, offset + lengths[k]!), hostTimeMs: Number(times[k]) / 1000 });
      offset += lengths[k]!;
    }
    const nowMs = notes.at(-1)!.hostTimeMs;
    const r = await api.step(packBatch(notes, 0), nowMs, false);
    if (r.frameCount) frames.push(r.frames);
    i = end;
    if (!calibrated && i >= cut) {
      expect(api.calibrate('still', a, b).ok).toBe(true);
      expect(api.calibrate('tpose', a, b).ok).toBe(true);
      calibrated = true;
    }
  }
  records.free();
  const all = new Float32Array(frames.reduce((s, f) => s + f.length, 0));
  frames.reduce((o, f) => (all.set(f, o), o + f.length), 0);
  return { layout: opened.layout, frames: all, opened };
}

describe('pose model in the worker pipeline', () => {
  it('poses the demo after its T-pose, the same whatever the step size', async () => {
    const small = await run(1);
    const big = await run(40);
    expect(small.opened.poseModel?.name).toBe('uip');
    const { layout } = small;
    const [po] = layoutRange(layout, 'pose_wxyz')!;
    const [ro] = layoutRange(layout, 'root_m')!;
    const [to] = layoutRange(layout, 'time_s')!;
    const count = small.frames.length / layout.stride;
    expect(big.frames.length / layout.stride).toBe(count);
    let posed = 0;
    let worst = 0;
    for (let k = 0; k < count; k++) {
      const f = small.frames.subarray(k * layout.stride, (k + 1) * layout.stride);
      const g = big.frames.subarray(k * layout.stride, (k + 1) * layout.stride);
      expect(g[to]).toBe(f[to]);
      if (!Number.isFinite(f[po]!)) continue;
      posed++;
      for (let j = 0; j < 24; j++) expect(Math.hypot(...f.subarray(po + 4 * j, po + 4 * j + 4))).toBeCloseTo(1, 4);
      for (let c = 0; c < 99; c++) worst = Math.max(worst, Math.abs(f[po + c]! - g[po + c]!));
      // Standing on the floor: the pelvis stays between 0.6 and 1.2 m up.
      expect(f[ro + 1]).toBeGreaterThan(0.6);
      expect(f[ro + 1]).toBeLessThan(1.2);
    }
    // Posed from the T-pose on: the clip and the blend into it (frames before are NaN).
    expect(posed).toBeGreaterThan(200);
    expect(worst).toBeLessThan(1e-4);
  }, 120_000);

  it('refuses a sidecar of another format, and the session runs on without poses', async () => {
    const api = createPipelineApi(async () => wasm as unknown as CoreModule, async () => {
      throw new Error('pose model models/x.json: format "uip-pose-onnx/0", expected uip-pose-onnx/1');
    });
    const opened = await api.open({ model_rate_hz: 60, body_height_m: 1.75 }, { poseModelUrl: 'models/x' });
    expect(opened.poseModel).toBeUndefined();
    expect(opened.poseModelError).toMatch(/format/);
    expect(layoutRange(opened.layout, 'pose_wxyz')).toBeUndefined();
    expect(() => checkSidecar({ format: 'uip-pose-onnx/1', input: { shape: [1, 87] } }, 'old.json')).toThrow(/older than the multi-frame step/);
  });
});
