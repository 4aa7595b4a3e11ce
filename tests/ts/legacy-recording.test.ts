// Recordings made before the frame fields took the core's names still open, replay,
// re-process and export: the committed fixture (tests/fixtures/browser-made.uiprec, pose
// frames as `pose_wxyz` / `root_m`) and a recording built here the way the app wrote
// one then (the core's orientations as `quat_world_xyzw`, x y z w), both read through
// the library as the app reads them, with the real wasm core behind it.
import { readFileSync } from 'node:fs';
import { gunzipSync } from 'node:zlib';
import { beforeAll, describe, expect, it } from 'vitest';
import init, * as wasm from '../../web/src/wasm/pkg/uip_wasm.js';
import { CORE_FRAME_LAYOUT, layoutRange, type FrameLayout } from '../../web/src/features/live-capture/shared/pipeline-config';
import { createPipelineApi } from '../../web/src/features/live-capture/worker/pipeline';
import { Library, type FileBridge, type LoadedRecording } from '../../web/src/features/recordings/client/library';
import type { RecordingStore } from '../../web/src/features/recordings/client/recording-store';
import { compareFrames, reprocess, type ReprocessBridge } from '../../web/src/features/recordings/client/reprocess';
import { writeBvh } from '../../web/src/features/recordings/shared/bvh';
import { signalsCsv } from '../../web/src/features/recordings/shared/csv';
import { pelvisRestOf } from '../../web/src/features/recordings/shared/legacy-names';
import { writeSmplNpz } from '../../web/src/features/recordings/shared/npz';
import { poseFrames } from '../../web/src/features/recordings/shared/pose-frames';
import { writeRecordingFile, type RecordingManifest } from '../../web/src/features/recordings/shared/recording-file';
import { packPoses } from '../../web/src/features/viewer/shared/avatar-messages';
import { FRAME, POSE, SENSORS } from '../../web/src/generated/layout';

const root = new URL('../../', import.meta.url);
const clip = JSON.parse(readFileSync(new URL('public/viewer/cmu-02_01.json', root), 'utf8')) as {
  frames: { rot_wxyz: number[][]; root_m: number[] }[];
};
const demo = JSON.parse(readFileSync(new URL('public/demo/index.json', root), 'utf8')).streams[0];
const demoRaw = gunzipSync(readFileSync(new URL(`public/demo/${demo.file}`, root)));

let library: Library;
let bridge: ReprocessBridge;
beforeAll(async () => {
  await init({ module_or_path: readFileSync(new URL('web/src/wasm/pkg/uip_wasm_bg.wasm', root)) });
  const api = createPipelineApi(async () => wasm);
  // The worker bridge's calls, made in this thread (the signal is the bridge's own business).
  bridge = {
    open: (_s, config, options) => api.open(config, options),
    step: (_s, batch, nowMs, wantStats) => api.step(batch, nowMs, wantStats),
    calibrate: async (_s, step, a, b) => api.calibrate(step, a, b),
  };
  const codec = {
    parseRawStream: async (_s: AbortSignal, file: Uint8Array, allowTruncated = false, maxRecords?: number) => api.parseRawStream(file, allowTruncated, maxRecords),
    encodeRawStream: async (_s: AbortSignal, records: Parameters<typeof api.encodeRawStream>[0]) => api.encodeRawStream(records),
  };
  // Opening a file touches no store (only importing does).
  library = new Library({} as RecordingStore, () => codec as unknown as FileBridge);
});

const manifest = (layout: FrameLayout): Omit<RecordingManifest, 'raw' | 'frames'> & { frames: { layout: FrameLayout } } => ({
  format: 'uip-recording',
  version: 1,
  id: 'legacy',
  name: 'before the rename',
  created_utc: '2026-12-01T12:00:00.000Z',
  duration_s: 10,
  app: { name: 'ultra-inertial-poser', version: 'test' },
  core: { kind: 'pipeline', protocol_version: 1 },
  model: null,
  source: 'demo',
  body_height_m: demo.height_m,
  pipeline_config: { model_rate_hz: 60, body_height_m: demo.height_m },
  calibration: [],
  restarts_us: [],
  session_offset_ms: 0,
  frames: { layout },
  recovered: false,
});

describe('recordings from before the rename', () => {
  it('the committed fixture (pose_wxyz, root_m) opens under the new names and exports its pose', async () => {
    const rec = await library.open(new Uint8Array(readFileSync(new URL('tests/fixtures/browser-made.uiprec', root))));
    const layout = rec.manifest.frames.layout;
    expect(layoutRange(layout, 'pose_wxyz')).toBeUndefined();
    expect(layoutRange(layout, 'root_m')).toBeUndefined();
    expect(layoutRange(layout, 'pose_local_wxyz')?.[1]).toBe(POSE.fields.pose_local_wxyz.len);
    expect(pelvisRestOf(rec.manifest)).toEqual([0, 0, 0]); // its root was the world pelvis
    const pose = poseFrames(layout, rec.frames, pelvisRestOf(rec.manifest));
    expect(pose.count).toBe(clip.frames.length);
    clip.frames.forEach((f, k) => {
      for (let c = 0; c < 3; c++) expect(pose.rootM[3 * k + c]).toBeCloseTo(f.root_m[c]!, 4);
      f.rot_wxyz.forEach((q, j) => {
        const n = Math.hypot(...q);
        const at = k * POSE.fields.pose_local_wxyz.len + 4 * j;
        const dot = q.reduce((s, v, i) => s + (v / n) * pose.rotWxyz[at + i]!, 0);
        expect(Math.abs(dot)).toBeGreaterThan(1 - 1e-6);
      });
    });
    expect(writeBvh(pose, rec.manifest.body_height_m)).toMatch(/^HIERARCHY[\s\S]*Frames: 86/);
    expect(writeSmplNpz(pose).length).toBeGreaterThan(1000);
    expect(signalsCsv(layout, rec.frames).split('\n')[0]).toMatch(/^time_s,pose_local_wxyz\[0\],/);
    // Replay: the avatar gets every frame's pose, the pelvis where the clip has it.
    const shown = packPoses(layout, rec.frames, rec.frames.length / layout.stride, pelvisRestOf(rec.manifest))!;
    expect(shown.timesS).toHaveLength(clip.frames.length);
    // Written again, it carries the new names and reads the same.
    const again = await library.open(await library.file(rec));
    expect(again.manifest.frames.layout).toEqual(layout);
    expect(again.frames).toEqual(rec.frames);
  });

  it('a recording with quat_world_xyzw (x y z w) reads in w x y z and re-processes to the same orientations', async () => {
    // What the app records today, from the demo's raw stream through the real core...
    const records = wasm.parseRawStream(demoRaw, false);
    const n = records.length;
    records.free();
    const current: LoadedRecording = {
      manifest: { ...manifest(CORE_FRAME_LAYOUT), raw: { file: 'raw.uipraw', notifications: n, crc32: 0 }, frames: { file: 'frames.f32', count: 0, stride: CORE_FRAME_LAYOUT.stride, layout: CORE_FRAME_LAYOUT, crc32: 0 } },
      raw: await library.bridge.parseRawStream(new AbortController().signal, demoRaw),
      frames: new Float32Array(0),
    };
    const now = await reprocess(current, bridge);
    expect(now.frameCount).toBeGreaterThan(300);
    const [ori, oriLen] = layoutRange(now.layout, 'ori_world_wxyz')!;
    expect(oriLen).toBe(4 * SENSORS.length);
    // ... written as the app wrote it before the rename: x y z w, under the old name.
    const oldLayout: FrameLayout = { ...now.layout, quat_world_xyzw: [ori, oriLen] };
    delete oldLayout.ori_world_wxyz;
    const oldFrames = now.frames.slice();
    for (let f = 0; f < now.frameCount; f++) {
      for (let q = f * FRAME.stride + ori; q < f * FRAME.stride + ori + oriLen; q += 4) {
        const [w, x, y, z] = now.frames.subarray(q, q + 4);
        oldFrames.set([x!, y!, z!, w!], q);
      }
    }
    const file = writeRecordingFile(manifest(oldLayout), demoRaw, oldFrames, n);
    const rec = await library.open(file);
    expect(layoutRange(rec.manifest.frames.layout, 'quat_world_xyzw')).toBeUndefined();
    expect(rec.frames).toEqual(now.frames);
    // Re-processing it compares every quantity under one name, the orientations included.
    const again = await reprocess(rec, bridge);
    const diffs = compareFrames({ layout: rec.manifest.frames.layout, frames: rec.frames, offsetMs: 0 }, { layout: again.layout, frames: again.frames, offsetMs: 0 });
    const oriDiff = diffs.find((d) => d.name === 'ori_world_wxyz')!;
    expect(oriDiff.pairs).toBe(now.frameCount);
    expect(oriDiff.maxAbs).toBe(0);
  }, 60_000);
});
