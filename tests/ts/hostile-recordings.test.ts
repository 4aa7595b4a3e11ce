// Hostile recording files against the real reader, library and re-processing (the wasm
// core in Node): the freeze file, frame explosions, bombs and the small items of the
// audit (docs/recording-format.md "Limits"). Each case was accepted, hung or allocated
// without bound before the limits; each must now be refused with a typed error naming
// what is wrong (or, for gaps, clamped), fast.
import { beforeAll, describe, expect, it } from 'vitest';
import { CORE_FRAME_LAYOUT } from '../../web/src/features/live-capture/shared/pipeline-config';
import { withPoseFields } from '../../web/src/features/pose/shared/pose-layout';
import { reprocess } from '../../web/src/features/recordings/client/reprocess';
import { RECORDING_LIMITS, readRecordingFile, RecordingFileError, RecordingLimitError } from '../../web/src/features/recordings/shared/recording-file';
import { FIXTURE, fixtureParts, freezeFile, gapFile, rawStream, recording, zerosDeflated, zip as zipParts } from '../support/hostile-files.mjs';
import { nodeRecordings } from '../support/node-recordings';

let env: Awaited<ReturnType<typeof nodeRecordings>>;
beforeAll(async () => {
  env = await nodeRecordings();
});

/** The error `fn` rejects with (fails if it resolves). */
async function refusal(fn: () => unknown): Promise<Error> {
  try {
    await fn();
  } catch (e) {
    return e as Error;
  }
  throw new Error('accepted');
}

const withManifest = (patch: (m: Record<string, unknown>) => void) => {
  const p = fixtureParts();
  patch(p.manifest);
  return recording(p);
};

describe('hostile recordings', () => {
  it('the fixture itself opens and re-processes (the cases below differ from it in one thing)', async () => {
    const rec = await env.open(FIXTURE);
    const r = await reprocess(rec, env.reprocessBridge());
    expect(r.frameCount).toBeGreaterThan(300);
    expect(r.gapsClamped).toBe(0);
  });

  it('the freeze file (a calibration without end_ms) is refused within 1 s, by the reader and by re-processing', async () => {
    const t0 = performance.now();
    const e = await refusal(() => env.open(freezeFile()));
    expect(e).toBeInstanceOf(RecordingFileError);
    expect(e.message).toMatch(/calibration\[0\] lacks start_ms and end_ms/);
    // Re-processing a recording that never went through the reader (the library's own
    // sessions) checks the same fields.
    const rec = await env.open(FIXTURE);
    for (const bad of [{ step: 'tpose', start_ms: 1000, ok: true }, { step: 'tpose', start_ms: 0, end_ms: 'soon', ok: true }, { step: 'jump', start_ms: 0, end_ms: 1, ok: true }]) {
      const r = await refusal(() => reprocess({ ...rec, manifest: { ...rec.manifest, calibration: [bad as never] } }, env.reprocessBridge()));
      expect(r).toBeInstanceOf(RecordingFileError);
      expect(r.message).toMatch(/calibration\[0\]/);
    }
    expect(performance.now() - t0).toBeLessThan(1000);
  });

  it('frame explosions: a model rate of 1e5 Hz is refused, two 71-minute gaps are clamped', async () => {
    const fast = await refusal(() => env.open(withManifest((m) => ((m.pipeline_config as Record<string, unknown>).model_rate_hz = 1e5))));
    expect(fast).toBeInstanceOf(RecordingLimitError);
    expect((fast as RecordingLimitError).limit).toBe('modelRateHz');
    expect(fast.message).toMatch(/model_rate_hz is 100000, outside 10-240 Hz/);
    const long = await refusal(() => env.open(withManifest((m) => (m.duration_s = 5 * 3600))));
    expect((long as RecordingLimitError).limit).toBe('durationS');
    // Unknown config keys would be refused by the core anyway; here, before it.
    const key = await refusal(() => env.open(withManifest((m) => ((m.pipeline_config as Record<string, unknown>).imu_rate_hz = 1))));
    expect(key.message).toMatch(/pipeline_config holds an unknown key "imu_rate_hz"/);

    const gaps = await env.open(gapFile());
    const t0 = performance.now();
    const r = await reprocess(gaps, env.reprocessBridge());
    const ms = performance.now() - t0;
    expect(r.gapsClamped).toBe(2);
    // 6.8 s of packets: about 410 frames, not the 516,000 the gaps would make.
    expect(r.frameCount).toBeLessThan(700);
    expect(ms).toBeLessThan(5000);
  });

  it('bombs are refused before they are inflated, naming the limit', async () => {
    const p = fixtureParts();
    // An extra entry inflating to 1 GiB: refused from the directory alone.
    const gib = zerosDeflated(2 ** 30);
    let t0 = performance.now();
    const extra = await refusal(() => readRecordingFile(recording(p, { extra: [{ name: 'padding.bin', ...gib }] })));
    expect(extra.message).toMatch(/holds 4 entries|unexpected entry/);
    expect(performance.now() - t0).toBeLessThan(500);
    // raw.uipraw honestly declaring 1 GiB: over the raw-stream limit.
    t0 = performance.now();
    const big = await refusal(() => readRecordingFile(zipWithRaw(gib)));
    expect((big as RecordingLimitError).limit).toBe('rawStreamBytes');
    expect(performance.now() - t0).toBeLessThan(500);
    // frames.f32 of 200 MiB zeros in 200 KiB: over the deflate ratio.
    const zeros = zerosDeflated(200 * 2 ** 20);
    const ratio = await refusal(() => readRecordingFile(zipWithFrames(zeros)));
    expect((ratio as RecordingLimitError).limit).toBe('deflateRatio');
    // An entry that inflates past the size its directory declares stops there.
    const lying = await refusal(() => readRecordingFile(zipWithRaw({ ...zerosDeflated(2 ** 30), size: 4096 })));
    expect(lying.message).toMatch(/raw\.uipraw inflates to more than the 4096 bytes its directory entry declares/);
    // 2 million notifications in a file whose duration allows 15,620.
    const many = rawStream(2_000_000);
    const notes = await refusal(() =>
      env.open(
        recording({
          ...p,
          raw: many,
          manifest: { ...p.manifest, raw: { ...p.manifest.raw, notifications: 2_000_000 } },
        }),
      ),
    );
    expect(notes).toBeInstanceOf(RecordingLimitError);
    expect(notes.message).toMatch(/raw\.notifications is 2000000; at most 15620 for 6\.81 s/);
    // The raw stream holding more notifications than the manifest says: the core's reader
    // stops past the count (a typed error, not a plain Error).
    const more = await refusal(() => env.open(recording({ ...p, raw: rawStream(500) })));
    expect(more).toBeInstanceOf(RecordingFileError);
    expect(more.message).toMatch(/raw\.uipraw holds more notifications than the 341 the manifest says/);
    const fewer = await refusal(() => env.open(recording({ ...p, raw: rawStream(300, 1000, 20) })));
    expect(fewer).toBeInstanceOf(RecordingFileError);
    expect(fewer.message).toMatch(/raw\.uipraw holds 300 notifications, the manifest says 341/);

    function zipWithRaw(raw: { deflated: Uint8Array; size: number; crc: number }) {
      return zipParts([
        { name: 'manifest.json', data: Buffer.from(JSON.stringify(p.manifest)) },
        { name: 'raw.uipraw', ...raw },
        { name: 'frames.f32', data: p.frames },
      ]);
    }
    function zipWithFrames(frames: { deflated: Uint8Array; size: number; crc: number }) {
      const m = structuredClone(p.manifest);
      m.frames.count = frames.size / 4 / m.frames.stride;
      m.frames.crc32 = frames.crc;
      m.duration_s = 3 * 3600;
      return zipParts([
        { name: 'manifest.json', data: Buffer.from(JSON.stringify(m)) },
        { name: 'raw.uipraw', data: p.raw },
        { name: 'frames.f32', ...frames },
      ]);
    }
  });

  it('the raw-stream limits are one, and a stream over it is refused before it enters wasm memory', async () => {
    expect(env.wasm.rawStreamMaxBytes()).toBe(RECORDING_LIMITS.rawStreamBytes);
    const huge = new Uint8Array(RECORDING_LIMITS.rawStreamBytes + 1);
    huge.set(rawStream(0));
    const before = env.wasmMemoryBytes();
    const e = await refusal(() => env.library.bridge.parseRawStream(new AbortController().signal, huge));
    expect(e.name).toBe('RawStreamError');
    expect(e.message).toMatch(/268435457 bytes exceeds the limit of 256 MiB/);
    expect(env.wasmMemoryBytes()).toBe(before);
  });

  it('small items: the reserved flags byte, app, layout', async () => {
    const p = fixtureParts();
    const flagged = p.raw.slice();
    flagged[7] = 2;
    const flags = await refusal(() => env.open(recording({ ...p, raw: flagged })));
    expect(flags.name).toBe('RawStreamError');
    expect(flags.message).toMatch(/reserved flags byte is 0x02/);
    expect((await refusal(() => env.open(withManifest((m) => delete m.app)))).message).toMatch(/manifest field app is not \{name, version\}/);
    const layouts: [string, (l: Record<string, unknown>) => void][] = [
      ['past the frame', (l) => (l.pose_wxyz = [50, 96])],
      ['negative', (l) => (l.root_m = [-1, 3])],
      ['not a pair', (l) => (l.root_m = 'here')],
      ['no time', (l) => delete l.time_s],
    ];
    for (const [what, patch] of layouts) {
      const e = await refusal(() => env.open(withManifest((m) => patch((m.frames as { layout: Record<string, unknown> }).layout))));
      expect(e, what).toBeInstanceOf(RecordingFileError);
      expect(e.message, what).toMatch(/frames\.layout/);
    }
    // The core's own layout (sensor names, pairs as [name, name], pose fields) is taken.
    const coreLayout = withPoseFields(CORE_FRAME_LAYOUT);
    const twoFrames = new Float32Array(2 * coreLayout.stride).fill(0.5);
    const real = await env.open(recording({ ...p, manifest: { ...p.manifest, frames: { ...p.manifest.frames, layout: coreLayout, stride: coreLayout.stride } }, frames: new Uint8Array(twoFrames.buffer) }));
    expect(real.frames.length).toBe(2 * coreLayout.stride);
    // A frame time that is not a number (replay seeks by it).
    const frames = new Float32Array(p.frames.slice().buffer);
    frames[100 * 3] = NaN;
    expect((await refusal(() => env.open(recording({ ...p, frames: new Uint8Array(frames.buffer) })))).message).toMatch(/frame 3 has no time/);
  });

  it('re-processing can be cancelled and yields to the event loop', async () => {
    const rec = await env.open(FIXTURE);
    const controller = new AbortController();
    let ticks = 0;
    const timer = setInterval(() => ticks++, 0);
    const run = reprocess(rec, env.reprocessBridge(), { signal: controller.signal, onProgress: () => controller.abort(new DOMException('cancelled', 'AbortError')) });
    const e = await refusal(() => run);
    clearInterval(timer);
    expect(e.name).toBe('AbortError');
    expect(ticks).toBeGreaterThan(0);
  });
});
