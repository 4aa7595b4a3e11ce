// The recording file (`.uiprec`, docs/recording-format.md "Recording"): one zip holding
// the manifest (JSON), the raw stream exactly as received (`raw.uipraw`, written by the
// core's raw-stream writer) and the computed frames (`frames.f32`, little-endian
// float32, `stride` floats per frame as in the manifest's layout). Pure: the raw stream
// stays bytes here; the worker reads and writes it.
import { unzipSync, zipSync, type Zippable } from 'fflate';
import type { FrameLayout } from '../../live-capture/shared/pipeline-config';
import { crc32 } from './crc32';

export const RECORDING_FORMAT = 'uip-recording';
/** Manifest version this code writes; it reads this one only. */
export const RECORDING_VERSION = 1;
export const RECORDING_EXTENSION = '.uiprec';
export const RECORDING_MIME = 'application/vnd.uip.recording+zip';

/** A calibration step as run during the capture (times on the recording clock). */
export interface RecordedCalibration {
  step: string;
  start_ms: number;
  end_ms: number;
  ok: boolean;
  reason?: string;
}

export interface RecordingManifest {
  format: typeof RECORDING_FORMAT;
  version: number;
  id: string;
  name: string;
  /** Wall-clock start, ISO 8601 UTC. */
  created_utc: string;
  /** Time of the last notification, s after the recording started. */
  duration_s: number;
  app: { name: string; version: string };
  core: { kind: string; protocol_version: number };
  /** The pose model that computed `frames`, when there was one. */
  model: { name?: string; version?: string; [k: string]: unknown } | null;
  /** Transport kind (`demo`, `ble-gateway`, …). */
  source: string;
  body_height_m: number;
  /** What the pipeline was opened with. */
  pipeline_config: Record<string, unknown>;
  calibration: RecordedCalibration[];
  /** Times (µs, recording clock) where the source started over (a looping replay): the
   * core was opened afresh there, so re-processing does the same. */
  restarts_us: number[];
  /** Session-clock ms at the recording's start: frame `time_s` × 1000 minus this is the
   * recording clock. */
  session_offset_ms: number;
  raw: { file: 'raw.uipraw'; notifications: number; crc32: number };
  frames: { file: 'frames.f32'; count: number; stride: number; layout: FrameLayout; crc32: number };
  /** The capture ended by a crash or reload and was recovered from browser storage. */
  recovered: boolean;
}

/** What is wrong with a recording file, in words; `part` names the entry or field. */
export class RecordingFileError extends Error {
  constructor(
    message: string,
    readonly part: string,
  ) {
    super(`recording file: ${message}`);
    this.name = 'RecordingFileError';
  }
}

export interface RecordingContents {
  manifest: RecordingManifest;
  /** The raw stream file (parse it with the worker bridge's `parseRawStream`). */
  rawStream: Uint8Array;
  frames: Float32Array;
}

/** Bytes of a float array as little-endian float32 (every platform the app runs on is
 * little-endian; checked so a big-endian one fails loudly rather than writes garbage). */
function floatBytes(frames: Float32Array): Uint8Array {
  if (new Uint8Array(Uint16Array.of(1).buffer)[0] !== 1) throw new Error('recording file: big-endian host');
  return new Uint8Array(frames.buffer, frames.byteOffset, frames.byteLength);
}

/** Writes the file. `manifest` gets the entry checksums and counts filled in. */
export function writeRecordingFile(
  manifest: Omit<RecordingManifest, 'raw' | 'frames'> & { frames: { layout: FrameLayout } },
  rawStream: Uint8Array,
  frames: Float32Array,
  rawNotifications: number,
): Uint8Array {
  const stride = manifest.frames.layout.stride;
  if (frames.length % stride !== 0) throw new RangeError(`recording file: ${frames.length} floats is not whole frames of ${stride}`);
  const frameBytes = floatBytes(frames);
  const full: RecordingManifest = {
    ...manifest,
    format: RECORDING_FORMAT,
    version: RECORDING_VERSION,
    raw: { file: 'raw.uipraw', notifications: rawNotifications, crc32: crc32(rawStream) },
    frames: { file: 'frames.f32', count: frames.length / stride, stride, layout: manifest.frames.layout, crc32: crc32(frameBytes) },
  };
  const files: Zippable = {
    'manifest.json': [new TextEncoder().encode(JSON.stringify(full, null, 1)), { level: 6 }],
    'raw.uipraw': [rawStream, { level: 1 }],
    'frames.f32': [frameBytes, { level: 1 }],
  };
  return zipSync(files, { mtime: new Date(full.created_utc) });
}

const isObject = (v: unknown): v is Record<string, unknown> => typeof v === 'object' && v !== null && !Array.isArray(v);

/** Reads and checks the file. Throws `RecordingFileError` saying what is wrong: not a
 * zip, an entry missing, a checksum that does not match (a flipped bit), a truncated
 * entry, a newer version, a manifest field of the wrong kind. */
export function readRecordingFile(bytes: Uint8Array): RecordingContents {
  if (bytes.length < 22 || bytes[0] !== 0x50 || bytes[1] !== 0x4b) {
    throw new RecordingFileError('not a recording (a .uiprec file is a zip; this one does not start with "PK")', 'file');
  }
  let entries: Record<string, Uint8Array>;
  try {
    entries = unzipSync(bytes);
  } catch (e) {
    const why = e instanceof Error ? e.message : String(e);
    throw new RecordingFileError(`the zip container is damaged or cut short (${why})`, 'zip');
  }
  checkZipCrcs(bytes, entries);
  const need = (name: string) => {
    const entry = entries[name];
    if (!entry) throw new RecordingFileError(`${name} is missing`, name);
    return entry;
  };
  let manifest: RecordingManifest;
  try {
    manifest = JSON.parse(new TextDecoder('utf-8', { fatal: true }).decode(need('manifest.json'))) as RecordingManifest;
  } catch (e) {
    if (e instanceof RecordingFileError) throw e;
    throw new RecordingFileError(`manifest.json is not valid JSON (${e instanceof Error ? e.message : e})`, 'manifest.json');
  }
  checkManifest(manifest);
  const rawStream = need('raw.uipraw');
  if (crc32(rawStream) !== manifest.raw.crc32) throw new RecordingFileError('raw.uipraw does not match its checksum', 'raw.uipraw');
  const frameBytes = need('frames.f32');
  if (crc32(frameBytes) !== manifest.frames.crc32) throw new RecordingFileError('frames.f32 does not match its checksum', 'frames.f32');
  const expected = manifest.frames.count * manifest.frames.stride * 4;
  if (frameBytes.length !== expected) {
    throw new RecordingFileError(`frames.f32 holds ${frameBytes.length} bytes, the manifest says ${manifest.frames.count} frames of ${manifest.frames.stride} floats (${expected} bytes)`, 'frames.f32');
  }
  const frames = new Float32Array(frameBytes.slice().buffer);
  return { manifest, rawStream, frames };
}

/** Compares each entry with the CRC-32 its central directory record holds. */
function checkZipCrcs(zip: Uint8Array, entries: Record<string, Uint8Array>): void {
  const view = new DataView(zip.buffer, zip.byteOffset, zip.byteLength);
  let eocd = zip.length - 22;
  while (eocd >= 0 && view.getUint32(eocd, true) !== 0x06054b50) eocd--;
  if (eocd < 0) throw new RecordingFileError('the zip directory is missing (file cut short?)', 'zip');
  const count = view.getUint16(eocd + 10, true);
  let at = view.getUint32(eocd + 16, true);
  const names = new TextDecoder();
  for (let i = 0; i < count; i++) {
    if (at + 46 > zip.length || view.getUint32(at, true) !== 0x02014b50) throw new RecordingFileError('the zip directory is damaged', 'zip');
    const crc = view.getUint32(at + 16, true);
    const nameLength = view.getUint16(at + 28, true);
    const name = names.decode(zip.subarray(at + 46, at + 46 + nameLength));
    const entry = entries[name];
    if (entry && crc32(entry) !== crc) throw new RecordingFileError(`${name} is damaged (zip checksum mismatch)`, name);
    at += 46 + nameLength + view.getUint16(at + 30, true) + view.getUint16(at + 32, true);
  }
}

function checkManifest(m: unknown): asserts m is RecordingManifest {
  const bad = (field: string, what: string) => new RecordingFileError(`manifest field ${field} ${what}`, `manifest.json:${field}`);
  if (!isObject(m)) throw bad('(root)', 'is not an object');
  if (m.format !== RECORDING_FORMAT) throw bad('format', `is ${JSON.stringify(m.format)}, not "${RECORDING_FORMAT}"`);
  if (m.version !== RECORDING_VERSION) {
    throw bad('version', `is ${JSON.stringify(m.version)}; this app reads version ${RECORDING_VERSION} (a newer app wrote it?)`);
  }
  const num = (v: unknown) => typeof v === 'number' && Number.isFinite(v);
  for (const k of ['duration_s', 'body_height_m', 'session_offset_ms'] as const) if (!num(m[k])) throw bad(k, 'is not a number');
  for (const k of ['id', 'name', 'created_utc', 'source'] as const) if (typeof m[k] !== 'string') throw bad(k, 'is not a string');
  if (!Array.isArray(m.calibration)) throw bad('calibration', 'is not a list');
  if (!Array.isArray(m.restarts_us) || !m.restarts_us.every(num)) throw bad('restarts_us', 'is not a list of numbers');
  const raw = m.raw;
  if (!isObject(raw) || !num(raw.notifications) || !num(raw.crc32)) throw bad('raw', 'lacks notifications or crc32');
  const frames = m.frames;
  if (!isObject(frames) || !num(frames.count) || !num(frames.crc32) || !isObject(frames.layout)) throw bad('frames', 'lacks count, crc32 or layout');
  if (!(Number.isInteger(frames.stride) && (frames.stride as number) > 0 && frames.layout.stride === frames.stride)) {
    throw bad('frames.stride', 'is not a positive integer equal to the layout stride');
  }
}
