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
import { createPipelineApi } from '../../web/src/features/live-capture/worker/pipeline';
import { JOINTS, MODEL_INPUT, POSE } from '../../web/src/generated/layout';
import type { AvatarPoses } from '../../web/src/features/viewer/shared/avatar-messages';
import { packBatch } from '../../web/src/features/live-capture/shared/batch';
import { layoutRange, type DistanceFilter } from '../../web/src/features/live-capture/shared/pipeline-config';
import { PoseModel } from '../../web/src/features/pose/worker/pose-model';
import { checkSidecar } from '../../web/src/features/pose/shared/pose-layout';

const PUBLIC = new URL('../../public/', import.meta.url);
const demo = JSON.parse(readFileSync(new URL('demo/index.json', PUBLIC), 'utf8')).streams[0];
const raw = gunzipSync(readFileSync(new URL(`demo/${demo.file}`, PUBLIC)));

beforeAll(async () => {
  await init({ module_or_path: readFileSync(new URL('../../web/src/wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) });
  ort.env.wasm.numThreads = 1;
});

const shippedSidecar = () => JSON.parse(readFileSync(new URL('models/uip.json', PUBLIC), 'utf8'));
/** The shipped model; `distanceFilter` stands in for its sidecar's (`null`: a sidecar that
 * names none, as those exported before the field existed). */
const loadModel = async (distanceFilter?: DistanceFilter | null) => {
  const { distance_filter: shipped, ...rest } = shippedSidecar();
  const named = distanceFilter === undefined ? shipped : distanceFilter;
  const sidecar = checkSidecar({ ...rest, ...(named ? { distance_filter: named } : {}) }, 'models/uip.json');
  return PoseModel.fromBytes(ort as never, readFileSync(new URL('models/uip.onnx', PUBLIC)), sidecar);
};

/** The demo stream through a fresh pipeline in steps of `perStep` notifications; the
 * avatar's poses, when asked for, as the worker posts them to its port. `sidecarFilter`:
 * the model's sidecar names that distance filter. */
async function run(perStep: number, avatar = false, sidecarFilter?: DistanceFilter | null) {
  const api = createPipelineApi(async () => wasm, () => loadModel(sidecarFilter));
  const posted: AvatarPoses[] = [];
  const channel = avatar ? new MessageChannel() : undefined;
  if (channel) {
    channel.port2.onmessage = (e: MessageEvent<AvatarPoses>) => posted.push(e.data);
    api.attachAvatar(channel.port1);
  }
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
  await new Promise((r) => setTimeout(r, 50)); // the port's last messages
  channel?.port1.close();
  channel?.port2.close();
  const all = new Float32Array(frames.reduce((s, f) => s + f.length, 0));
  frames.reduce((o, f) => (all.set(f, o), o + f.length), 0);
  return { layout: opened.layout, frames: all, opened, posted };
}

/** Frame `k` of a run's frames. */
const frameOf = (r: { layout: { stride: number }; frames: Float32Array }, k: number) => r.frames.subarray(k * r.layout.stride, (k + 1) * r.layout.stride);

describe('pose model in the worker pipeline', () => {
  it('poses the demo after its T-pose, the same whatever the step size', async () => {
    const small = await run(1);
    const big = await run(40, true);
    expect(small.opened.poseModel?.name).toBe('uip');
    const { layout } = small;
    const [po] = layoutRange(layout, 'pose_local_wxyz')!;
    const [ro] = layoutRange(layout, 'root_pos_m')!;
    const rest = small.opened.poseModel!.pelvis_rest_m;
    const [to] = layoutRange(layout, 'time_s')!;
    const count = small.frames.length / layout.stride;
    expect(big.frames.length / layout.stride).toBe(count);
    let posed = 0;
    let worst = 0;
    for (let k = 0; k < count; k++) {
      const f = frameOf(small, k);
      const g = frameOf(big, k);
      expect(g[to]).toBe(f[to]);
      if (!Number.isFinite(f[po]!)) continue;
      posed++;
      for (let j = 0; j < JOINTS.length; j++) expect(Math.hypot(...f.subarray(po + 4 * j, po + 4 * j + 4))).toBeCloseTo(1, 4);
      for (let c = 0; c < POSE.stride; c++) worst = Math.max(worst, Math.abs(f[po + c]! - g[po + c]!));
      // Standing on the floor: the pelvis (the model's root plus its rest) stays between 0.6 and 1.2 m up.
      expect(f[ro + 1]! + rest[1]).toBeGreaterThan(0.6);
      expect(f[ro + 1]! + rest[1]).toBeLessThan(1.2);
    }
    // Posed from the T-pose on: the clip and the blend into it (frames before are NaN).
    expect(posed).toBeGreaterThan(200);
    expect(worst).toBeLessThan(1e-4);
    // The avatar's port got every posed frame's pose, in the core's pose layout, in order.
    const poses = big.posted.flatMap((m) => Array.from({ length: m.timesS.length }, (_, k) => ({ t: m.timesS[k]!, pose: m.poses.subarray(k * POSE.stride, (k + 1) * POSE.stride), rest: m.pelvisRestM })));
    expect(poses).toHaveLength(posed);
    let at = 0;
    for (let k = 0; k < count; k++) {
      const g = frameOf(big, k);
      if (!Number.isFinite(g[po]!)) continue;
      const p = poses[at++]!;
      expect(p.t).toBe(g[to]);
      expect(Array.from(p.pose)).toEqual(Array.from(g.subarray(po, po + POSE.stride)));
      expect(p.rest).toEqual(rest);
    }
  }, 120_000);

  it("fuses the ranges with the filter the model's sidecar names", async () => {
    const body = await run(40);
    const pairs = await run(40, false, null);
    expect(body.opened.distanceFilter).toBe('body'); // the shipped sidecar's: its training data came from the body filter
    expect(pairs.opened.distanceFilter).toBe('pairs'); // a sidecar that names none was trained on the pair filters
    const { layout } = pairs;
    const [d0, dn] = layoutRange(layout, 'distance_m')!;
    const [po] = layoutRange(layout, 'pose_local_wxyz')!;
    const count = pairs.frames.length / layout.stride;
    expect(body.frames.length / layout.stride).toBe(count);
    let posed = 0;
    let differ = 0;
    for (let k = 0; k < count; k++) {
      const f = frameOf(pairs, k);
      const g = frameOf(body, k);
      if (!Number.isFinite(f[po]!)) continue;
      posed++;
      expect(g.subarray(d0, d0 + dn).every(Number.isFinite)).toBe(true);
      if (g.subarray(d0, d0 + dn).some((v, i) => Math.abs(v - f[d0 + i]!) > 1e-3)) differ++;
    }
    expect(posed).toBeGreaterThan(200);
    expect(differ).toBeGreaterThan(0.9 * posed); // another filter, not the same one twice
    expect(() => checkSidecar({ ...shippedSidecar(), distance_filter: 'kalman' }, 'x.json')).toThrow(/distance_filter "kalman"/);
  }, 120_000);

  it('refuses a sidecar of another format, and the session runs on without poses', async () => {
    const api = createPipelineApi(async () => wasm, async () => {
      throw new Error('pose model models/x.json: format "uip-pose-onnx/0", expected uip-pose-onnx/1');
    });
    const opened = await api.open({ model_rate_hz: 60, body_height_m: 1.75 }, { poseModelUrl: 'models/x' });
    expect(opened.poseModel).toBeUndefined();
    expect(opened.poseModelError).toMatch(/format/);
    expect(layoutRange(opened.layout, 'pose_local_wxyz')).toBeUndefined();
    expect(() => checkSidecar({ format: 'uip-pose-onnx/1', input: { shape: [1, MODEL_INPUT.stride] } }, 'old.json')).toThrow(/older than the multi-frame step/);
  });

  it('checks the sidecar against the core layout, naming what differs', () => {
    const url = 'models/uip.json';
    expect(() => checkSidecar(shippedSidecar(), url)).not.toThrow();
    const tampered = (edit: (s: ReturnType<typeof shippedSidecar>) => void) => {
      const s = shippedSidecar();
      edit(s);
      return () => checkSidecar(s, url);
    };
    const first = Object.keys(MODEL_INPUT.fields)[0]!;
    // An input field one value longer (and the rest shifted): the core's layout says otherwise.
    expect(
      tampered((s) => {
        s.input.layout[0].len += 1;
        for (const f of s.input.layout.slice(1)) f.offset += 1;
        s.input.shape[2] += 1;
      }),
    ).toThrow(`input has ${MODEL_INPUT.stride + 1} values per frame, the core's model input ${MODEL_INPUT.stride}`);
    expect(tampered((s) => (s.input.layout[0].len += 1))).toThrow(new RegExp(`input layout ${first} \\[0, ${MODEL_INPUT.fields[first as keyof typeof MODEL_INPUT.fields].len + 1}\\].*differs from the core's model input ${first} \\[0, `));
    expect(tampered((s) => (s.input.layout[1].name = 'ori_root_frame_quat'))).toThrow(/input layout .*ori_root_frame_quat.* differs from the core's/);
    expect(tampered((s) => delete s.input.layout)).toThrow(/input.layout is missing/);
    expect(tampered((s) => s.input.sensors.reverse())).toThrow(/input sensors/);
    expect(tampered((s) => s.input.pairs.reverse())).toThrow(/input pairs/);
    // A pose output of another size, a missing one, joints in another order.
    expect(tampered((s) => (s.outputs.find((o: { name: string }) => o.name === 'pose_local_wxyz').shape = [1, 'frames', 23, 4]))).toThrow(
      `output pose_local_wxyz has shape [1,"frames",23,4], the core's pose layout ${JSON.stringify(POSE.fields.pose_local_wxyz.shape)} per frame`,
    );
    expect(tampered((s) => (s.outputs = s.outputs.filter((o: { name: string }) => o.name !== 'root_pos_m')))).toThrow(/no output root_pos_m/);
    expect(tampered((s) => s.joints.reverse())).toThrow(/joints .* the core's/);
  });
});
