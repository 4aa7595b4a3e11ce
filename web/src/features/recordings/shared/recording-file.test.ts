// The recording file: round trip, and every kind of damage named.
import { describe, expect, it } from 'vitest';
import { readRecordingFile, RecordingFileError, writeRecordingFile, type RecordingManifest } from './recording-file';
import { crc32 } from './crc32';
import { strToU8, unzipSync, zipSync } from 'fflate';

const layout = { stride: 4, time_s: [0, 1] as [number, number], distance_m: [1, 3] };
const manifest = {
  format: 'uip-recording',
  version: 1,
  id: 'x',
  name: 'test',
  created_utc: '2026-12-13T00:00:00.000Z',
  duration_s: 1,
  app: { name: 'ultra-inertial-poser', version: '0' },
  core: { kind: 'pipeline', protocol_version: 1 },
  model: null,
  source: 'demo',
  body_height_m: 1.75,
  pipeline_config: {},
  calibration: [],
  restarts_us: [],
  session_offset_ms: 0,
  frames: { layout },
  recovered: false,
} as Omit<RecordingManifest, 'raw' | 'frames'> & { frames: { layout: typeof layout } };
const raw = Uint8Array.from([0x55, 0x49, 0x50, 0x52, 0x41, 0x57, 1, 0]);
const frames = Float32Array.from({ length: 12 }, (_, i) => i / 3);

describe('recording file', () => {
  it('round-trips manifest, raw stream and frames', () => {
    const file = writeRecordingFile(manifest, raw, frames, 0);
    const back = readRecordingFile(file);
    expect(back.frames).toEqual(frames);
    expect(Array.from(back.rawStream)).toEqual(Array.from(raw));
    expect(back.manifest.frames).toMatchObject({ count: 3, stride: 4, crc32: crc32(new Uint8Array(frames.buffer)) });
  });

  it('crc32 is the IEEE one', () => {
    expect(crc32(strToU8('123456789'))).toBe(0xcbf43926);
  });

  it('names what is wrong', () => {
    const file = writeRecordingFile(manifest, raw, frames, 0);
    const err = (bytes: Uint8Array) => {
      try {
        readRecordingFile(bytes);
      } catch (e) {
        expect(e).toBeInstanceOf(RecordingFileError);
        return (e as Error).message;
      }
      throw new Error('accepted');
    };
    expect(err(strToU8('nope, not a zip at all'))).toMatch(/not a recording/);
    expect(err(file.slice(0, file.length - 30))).toMatch(/zip (container is damaged|directory is missing)/);
    const entries = unzipSync(file);
    const rezip = (patch: Record<string, Uint8Array | undefined>) => {
      const next = { ...entries, ...patch };
      for (const k of Object.keys(next)) if (!next[k]) delete next[k];
      return zipSync(next as Record<string, Uint8Array>);
    };
    expect(err(rezip({ 'frames.f32': undefined }))).toMatch(/frames\.f32 is missing/);
    expect(err(rezip({ 'manifest.json': strToU8('{"format": ') }))).toMatch(/manifest\.json is not valid JSON/);
    const m = JSON.parse(new TextDecoder().decode(entries['manifest.json']));
    expect(err(rezip({ 'manifest.json': strToU8(JSON.stringify({ ...m, version: 2 })) }))).toMatch(/version is 2; this app reads version 1/);
    expect(err(rezip({ 'manifest.json': strToU8(JSON.stringify({ ...m, body_height_m: 'tall' })) }))).toMatch(/body_height_m is not a number/);
    const flipped = entries['frames.f32']!.slice();
    flipped[5]! ^= 1;
    expect(err(rezip({ 'frames.f32': flipped }))).toMatch(/frames\.f32 does not match its checksum/);
    expect(err(rezip({ 'manifest.json': strToU8(JSON.stringify({ ...m, frames: { ...m.frames, count: 2 } })) }))).toMatch(/frames\.f32 holds 48 bytes/);
  });

  it('refuses frames that are not whole', () => {
    expect(() => writeRecordingFile(manifest, raw, new Float32Array(5), 0)).toThrow(/not whole frames/);
  });
});
