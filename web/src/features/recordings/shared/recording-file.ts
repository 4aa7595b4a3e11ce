// The recording file (`.uiprec`, docs/recording-format.md "Recording"): one zip holding
// the manifest (JSON), the raw stream exactly as received (`raw.uipraw`, written by the
// core's raw-stream writer) and the computed frames (`frames.f32`, little-endian
// float32, `stride` floats per frame as in the manifest's layout). Pure: the raw stream
// stays bytes here; the worker reads and writes it.
import { Inflate, zipSync, type Zippable } from 'fflate';
import { CALIBRATION_STEPS } from '../../calibration/shared/steps';
import { timeOffset, type FrameLayout } from '../../live-capture/shared/pipeline-config';
import { crc32 } from './crc32';
import { RECORDING_LIMITS, type RecordingLimit } from './recording-limits';

export { RECORDING_LIMITS, type RecordingLimit } from './recording-limits';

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

/** A file over one of the limits (`RECORDING_LIMITS`); `limit` names which. */
export class RecordingLimitError extends RecordingFileError {
  constructor(
    readonly limit: RecordingLimit,
    message: string,
    part: string,
  ) {
    super(message, part);
    this.name = 'RecordingLimitError';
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

/** The zip entries a recording holds, each with the most it may inflate to. */
const ENTRY_LIMITS: Record<string, number> = {
  'manifest.json': RECORDING_LIMITS.manifestBytes,
  'raw.uipraw': RECORDING_LIMITS.rawStreamBytes,
  'frames.f32': RECORDING_LIMITS.framesBytes,
};

const MiB = (n: number) => `${Math.round(n / 2 ** 20)} MiB`;

/** One entry of the zip's central directory (the authority on what the zip holds). */
interface ZipEntry {
  name: string;
  method: number;
  crc: number;
  compressedSize: number;
  size: number;
  /** Where its data starts in the file. */
  dataAt: number;
}

/** Reads and checks the file. Throws `RecordingFileError` saying what is wrong: not a
 * zip, an entry missing or unexpected, a limit exceeded (named, with its value), a
 * checksum that does not match (a flipped bit), a truncated entry, a newer version, a
 * manifest field of the wrong kind or out of range. Sizes are checked against the
 * limits (`RECORDING_LIMITS`) and against each other before anything is inflated, and
 * each entry inflates into a buffer of its declared size, never more. */
export function readRecordingFile(bytes: Uint8Array): RecordingContents {
  if (bytes.length < 22 || bytes[0] !== 0x50 || bytes[1] !== 0x4b) {
    throw new RecordingFileError('not a recording (a .uiprec file is a zip; this one does not start with "PK")', 'file');
  }
  if (bytes.length > RECORDING_LIMITS.fileBytes) {
    throw new RecordingLimitError('fileBytes', `the file is ${MiB(bytes.length)}, over the limit of ${MiB(RECORDING_LIMITS.fileBytes)}`, 'file');
  }
  const entries = zipDirectory(bytes);
  let inflatedTotal = 0;
  for (const e of entries.values()) {
    const limit = ENTRY_LIMITS[e.name]!;
    if (e.size > limit) throw new RecordingLimitError(limitName(e.name), `${e.name} would inflate to ${MiB(e.size)}, over the limit of ${MiB(limit)}`, e.name);
    inflatedTotal += e.size;
  }
  if (inflatedTotal > RECORDING_LIMITS.inflatedBytes) {
    throw new RecordingLimitError('inflatedBytes', `its entries would inflate to ${MiB(inflatedTotal)}, over the limit of ${MiB(RECORDING_LIMITS.inflatedBytes)}`, 'zip');
  }
  const need = (name: string) => {
    const entry = entries.get(name);
    if (!entry) throw new RecordingFileError(`${name} is missing`, name);
    return entry;
  };
  let manifest: RecordingManifest;
  try {
    manifest = JSON.parse(new TextDecoder('utf-8', { fatal: true }).decode(inflateEntry(bytes, need('manifest.json')))) as RecordingManifest;
  } catch (e) {
    if (e instanceof RecordingFileError) throw e;
    throw new RecordingFileError(`manifest.json is not valid JSON (${e instanceof Error ? e.message : e})`, 'manifest.json');
  }
  checkManifest(manifest);
  for (const e of entries.values()) {
    if (e.size >= 2 ** 20 && e.method === 8 && e.size > e.compressedSize * RECORDING_LIMITS.deflateRatio) {
      throw new RecordingLimitError('deflateRatio', `${e.name} would inflate ${Math.round(e.size / e.compressedSize)}-fold, over the limit of ${RECORDING_LIMITS.deflateRatio} (a zip bomb?)`, e.name);
    }
  }
  // The manifest says how big the other two entries are: a directory that disagrees is
  // refused before they are inflated.
  const rawEntry = need('raw.uipraw');
  const framesEntry = need('frames.f32');
  const expected = manifest.frames.count * manifest.frames.stride * 4;
  if (framesEntry.size !== expected) {
    throw new RecordingFileError(`frames.f32 holds ${framesEntry.size} bytes, the manifest says ${manifest.frames.count} frames of ${manifest.frames.stride} floats (${expected} bytes)`, 'frames.f32');
  }
  // Every notification takes at least 8 bytes of the stream (7 of record header, 1 of value).
  if (rawEntry.size < 8 + 8 * manifest.raw.notifications) {
    throw new RecordingFileError(`raw.uipraw holds ${rawEntry.size} bytes, too few for the ${manifest.raw.notifications} notifications the manifest says`, 'raw.uipraw');
  }
  const rawStream = inflateEntry(bytes, rawEntry);
  if (crc32(rawStream) !== manifest.raw.crc32) throw new RecordingFileError('raw.uipraw does not match its checksum', 'raw.uipraw');
  const frameBytes = inflateEntry(bytes, framesEntry);
  if (crc32(frameBytes) !== manifest.frames.crc32) throw new RecordingFileError('frames.f32 does not match its checksum', 'frames.f32');
  // A stored entry is a view of the file; an inflated one is a fresh buffer of its own.
  const frames = frameBytes.byteOffset % 4 === 0 && frameBytes.byteLength === frameBytes.buffer.byteLength
    ? new Float32Array(frameBytes.buffer)
    : new Float32Array(frameBytes.slice().buffer);
  checkFrames(manifest, frames);
  return { manifest, rawStream, frames };
}

const limitName = (entry: string): RecordingLimit =>
  entry === 'manifest.json' ? 'manifestBytes' : entry === 'raw.uipraw' ? 'rawStreamBytes' : 'framesBytes';

/** The zip's central directory: exactly the three entries, each stored or deflated. */
function zipDirectory(zip: Uint8Array): Map<string, ZipEntry> {
  const view = new DataView(zip.buffer, zip.byteOffset, zip.byteLength);
  let eocd = zip.length - 22;
  // The end record sits in the last 22 + 65535 (comment) bytes.
  while (eocd >= 0 && zip.length - eocd <= 22 + 0xffff && view.getUint32(eocd, true) !== 0x06054b50) eocd--;
  if (eocd < 0 || view.getUint32(eocd, true) !== 0x06054b50) throw new RecordingFileError('the zip directory is missing (file cut short?)', 'zip');
  const count = view.getUint16(eocd + 10, true);
  if (count > Object.keys(ENTRY_LIMITS).length) {
    throw new RecordingLimitError('entries', `the zip holds ${count} entries; a recording holds exactly ${Object.keys(ENTRY_LIMITS).join(', ')}`, 'zip');
  }
  let at = view.getUint32(eocd + 16, true);
  const names = new TextDecoder();
  const entries = new Map<string, ZipEntry>();
  for (let i = 0; i < count; i++) {
    if (at + 46 > zip.length || view.getUint32(at, true) !== 0x02014b50) throw new RecordingFileError('the zip directory is damaged', 'zip');
    const method = view.getUint16(at + 10, true);
    const crc = view.getUint32(at + 16, true);
    const compressedSize = view.getUint32(at + 20, true);
    const size = view.getUint32(at + 24, true);
    const nameLength = view.getUint16(at + 28, true);
    const local = view.getUint32(at + 42, true);
    const name = names.decode(zip.subarray(at + 46, at + 46 + nameLength));
    if (!(name in ENTRY_LIMITS)) throw new RecordingFileError(`the zip holds an unexpected entry ${JSON.stringify(name.slice(0, 80))}`, 'zip');
    if (entries.has(name)) throw new RecordingFileError(`the zip holds ${name} twice`, 'zip');
    if (method !== 0 && method !== 8) throw new RecordingFileError(`${name} uses zip method ${method} (only stored and deflate are read)`, name);
    if (method === 0 && compressedSize !== size) throw new RecordingFileError(`${name} is stored but its sizes differ`, name);
    if (local + 30 > zip.length || view.getUint32(local, true) !== 0x04034b50) throw new RecordingFileError(`${name}'s local header is damaged`, name);
    const dataAt = local + 30 + view.getUint16(local + 26, true) + view.getUint16(local + 28, true);
    if (dataAt + compressedSize > zip.length) throw new RecordingFileError(`${name} is cut short`, name);
    entries.set(name, { name, method, crc, compressedSize, size, dataAt });
    at += 46 + nameLength + view.getUint16(at + 30, true) + view.getUint16(at + 32, true);
  }
  return entries;
}

/** Inflates one entry into a buffer of exactly its declared size (fflate's streaming
 * `Inflate`, fed in slices, stopped as soon as it makes more than declared) and checks
 * it against the directory's CRC-32. */
function inflateEntry(zip: Uint8Array, e: ZipEntry): Uint8Array {
  const data = zip.subarray(e.dataAt, e.dataAt + e.compressedSize);
  let out: Uint8Array;
  if (e.method === 0) out = data;
  else {
    out = new Uint8Array(e.size);
    let length = 0;
    let over = false;
    const inflater = new Inflate((chunk) => {
      if (over || length + chunk.length > e.size) return void (over = true);
      out.set(chunk, length);
      length += chunk.length;
    });
    const SLICE = 1 << 16;
    try {
      for (let at = 0; at < data.length && !over; at += SLICE) inflater.push(data.subarray(at, at + SLICE), at + SLICE >= data.length);
    } catch (err) {
      throw new RecordingFileError(`${e.name} is damaged (${err instanceof Error ? err.message : err})`, e.name);
    }
    if (over) throw new RecordingFileError(`${e.name} inflates to more than the ${e.size} bytes its directory entry declares`, e.name);
    if (length !== e.size) throw new RecordingFileError(`${e.name} inflates to ${length} bytes, its directory entry declares ${e.size} (cut short?)`, e.name);
  }
  if (crc32(out) !== e.crc) throw new RecordingFileError(`${e.name} is damaged (zip checksum mismatch)`, e.name);
  return out;
}

const num = (v: unknown): v is number => typeof v === 'number' && Number.isFinite(v);
const int = (v: unknown): v is number => Number.isSafeInteger(v);
const inRange = (v: unknown, [lo, hi]: readonly [number, number]) => num(v) && v >= lo && v <= hi;

/** Checks every field re-processing, replay and the library take from a manifest,
 * against its type and the limits; throws `RecordingFileError` naming the field. Also
 * run on sessions from the library before re-processing them. */
export function checkManifest(m: unknown): asserts m is RecordingManifest {
  checkSessionManifest(m);
  const bad = (field: string, what: string) => new RecordingFileError(`manifest field ${field} ${what}`, `manifest.json:${field}`);
  const raw = (m as { raw?: unknown }).raw;
  if (!isObject(raw) || !int(raw.notifications) || !int(raw.crc32)) throw bad('raw', 'lacks notifications or crc32');
  const L = RECORDING_LIMITS;
  const maxNotifications = Math.min(L.notifications, Math.ceil(L.notificationRateHz * (m.duration_s + 1)));
  if (raw.notifications < 0 || raw.notifications > maxNotifications) {
    throw new RecordingLimitError(
      raw.notifications > L.notifications ? 'notifications' : 'notificationRateHz',
      `manifest field raw.notifications is ${raw.notifications}; at most ${maxNotifications} for ${m.duration_s} s (${L.notificationRateHz} per second, ${L.notifications} in all)`,
      'manifest.json:raw.notifications',
    );
  }
  const frames = m.frames as unknown as Record<string, unknown>;
  if (!int(frames.count) || (frames.count as number) < 0 || !int(frames.crc32)) throw bad('frames', 'lacks count or crc32');
  if (frames.count as number > L.frames) {
    throw new RecordingLimitError('frames', `manifest field frames.count is ${frames.count}, over the limit of ${L.frames}`, 'manifest.json:frames.count');
  }
  if (frames.stride !== (frames.layout as FrameLayout).stride) throw bad('frames.stride', 'is not the layout stride');
}

/** What a session's manifest must hold to be replayed or re-processed (a file's
 * manifest, less the entry counts and checksums it gets on export). */
export function checkSessionManifest(m: unknown): asserts m is Omit<RecordingManifest, 'raw'> {
  const bad = (field: string, what: string) => new RecordingFileError(`manifest field ${field} ${what}`, `manifest.json:${field}`);
  const L = RECORDING_LIMITS;
  if (!isObject(m)) throw bad('(root)', 'is not an object');
  if (m.format !== RECORDING_FORMAT) throw bad('format', `is ${JSON.stringify(m.format)?.slice(0, 40)}, not "${RECORDING_FORMAT}"`);
  if (m.version !== RECORDING_VERSION) {
    throw bad('version', `is ${JSON.stringify(m.version)?.slice(0, 40)}; this app reads version ${RECORDING_VERSION} (a newer app wrote it?)`);
  }
  for (const k of ['duration_s', 'body_height_m', 'session_offset_ms'] as const) if (!num(m[k])) throw bad(k, 'is not a number');
  const durationS = m.duration_s as number;
  if (!inRange(durationS, [0, L.durationS])) {
    throw new RecordingLimitError('durationS', `manifest field duration_s is ${durationS}, outside 0-${L.durationS} s`, 'manifest.json:duration_s');
  }
  for (const k of ['id', 'name', 'created_utc', 'source'] as const) {
    if (typeof m[k] !== 'string') throw bad(k, 'is not a string');
    if ((m[k] as string).length > L.textChars) throw bad(k, `is over ${L.textChars} characters`);
  }
  const app = m.app;
  if (!isObject(app) || typeof app.name !== 'string' || typeof app.version !== 'string') throw bad('app', 'is not {name, version} (strings)');
  const core = m.core;
  if (!isObject(core) || typeof core.kind !== 'string' || !num(core.protocol_version)) throw bad('core', 'is not {kind, protocol_version}');
  if (m.model !== null && !isObject(m.model)) throw bad('model', 'is not an object or null');
  checkPipelineConfig(m.pipeline_config, durationS);
  checkCalibration(m.calibration, durationS);
  const restarts = m.restarts_us;
  if (!Array.isArray(restarts) || !restarts.every((t) => inRange(t, [0, (durationS + 1) * 1e6]))) {
    throw bad('restarts_us', 'is not a list of times within the recording (µs)');
  }
  if (restarts.length > L.restarts) throw new RecordingLimitError('restarts', `manifest field restarts_us holds ${restarts.length} times, over the limit of ${L.restarts}`, 'manifest.json:restarts_us');
  const frames = m.frames;
  if (!isObject(frames) || !isObject(frames.layout)) throw bad('frames', 'lacks a layout');
  checkLayout(frames.layout);
}

/** The keys `new Pipeline(configJson)` takes, each with its allowed range. */
const PIPELINE_CONFIG_RANGES: Record<string, readonly [number, number]> = {
  model_rate_hz: RECORDING_LIMITS.modelRateHz,
  body_height_m: [1, 2.5],
  max_wait_ms: [0, 1000],
};

function checkPipelineConfig(c: unknown, durationS: number): void {
  const where = 'manifest.json:pipeline_config';
  if (!isObject(c)) throw new RecordingFileError('manifest field pipeline_config is not an object', where);
  for (const [k, v] of Object.entries(c)) {
    const range = PIPELINE_CONFIG_RANGES[k];
    if (!range) throw new RecordingFileError(`manifest field pipeline_config holds an unknown key ${JSON.stringify(k.slice(0, 40))}`, where);
    if (!inRange(v, range)) {
      if (k === 'model_rate_hz') throw new RecordingLimitError('modelRateHz', `manifest field pipeline_config.model_rate_hz is ${String(v).slice(0, 40)}, outside ${range[0]}-${range[1]} Hz`, where);
      throw new RecordingFileError(`manifest field pipeline_config.${k} is ${String(v).slice(0, 40)}, outside ${range[0]}-${range[1]}`, where);
    }
  }
  // Re-processing makes a frame per 1/rate s of the recording.
  const rate = (c.model_rate_hz as number | undefined) ?? 60;
  if (durationS * rate > RECORDING_LIMITS.frames) {
    throw new RecordingLimitError('frames', `re-processing ${durationS} s at ${rate} Hz would make ${Math.round(durationS * rate)} frames, over the limit of ${RECORDING_LIMITS.frames}`, where);
  }
}

function checkCalibration(list: unknown, durationS: number): void {
  const where = 'manifest.json:calibration';
  if (!Array.isArray(list)) throw new RecordingFileError('manifest field calibration is not a list', where);
  if (list.length > RECORDING_LIMITS.calibrations) {
    throw new RecordingLimitError('calibrations', `manifest field calibration holds ${list.length} steps, over the limit of ${RECORDING_LIMITS.calibrations}`, where);
  }
  // Times on the recording clock: a step may have begun before the recording did.
  const span: [number, number] = [-RECORDING_LIMITS.calibrationMs, (durationS + 1) * 1000];
  list.forEach((c: unknown, i) => {
    const bad = (what: string) => new RecordingFileError(`manifest field calibration[${i}] ${what}`, where);
    if (!isObject(c)) throw bad('is not an object');
    if (!(CALIBRATION_STEPS as readonly unknown[]).includes(c.step)) throw bad(`has step ${JSON.stringify(c.step)?.slice(0, 40)}, not one of ${CALIBRATION_STEPS.join(', ')}`);
    if (!inRange(c.start_ms, span) || !inRange(c.end_ms, span)) throw bad('lacks start_ms and end_ms within the recording (ms)');
    const length = (c.end_ms as number) - (c.start_ms as number);
    if (!(length >= 0 && length <= RECORDING_LIMITS.calibrationMs)) throw bad(`lasts ${length} ms (0-${RECORDING_LIMITS.calibrationMs} allowed)`);
    if (typeof c.ok !== 'boolean') throw bad('lacks ok (true or false)');
    if (c.reason !== undefined && typeof c.reason !== 'string') throw bad('has a reason that is not text');
  });
}

/** A frame layout: `stride`, each quantity's `[offset, length]` inside it (`time_s` may
 * be a bare offset), and the `sensors` and `pairs` name lists. */
function checkLayout(layout: Record<string, unknown>): asserts layout is FrameLayout {
  const bad = (what: string) => new RecordingFileError(`manifest field frames.layout ${what}`, 'manifest.json:frames.layout');
  const stride = layout.stride;
  if (!int(stride) || stride < 1 || stride > RECORDING_LIMITS.stride) throw bad(`has stride ${String(stride).slice(0, 40)} (1-${RECORDING_LIMITS.stride} allowed)`);
  if (!('time_s' in layout)) throw bad('lacks time_s');
  for (const [k, v] of Object.entries(layout)) {
    if (k === 'stride') continue;
    if (k === 'sensors' || k === 'pairs') {
      // Sensor names; pairs as [name, name].
      const name = (n: unknown): boolean => typeof n === 'string' || (Array.isArray(n) && n.length <= 2 && n.every((x) => typeof x === 'string'));
      if (!Array.isArray(v) || v.length > 64 || !v.every(name)) throw bad(`field ${k} is not a list of names`);
      continue;
    }
    const [offset, length] = typeof v === 'number' && k === 'time_s' ? [v, 1] : Array.isArray(v) && v.length === 2 ? v : [NaN, NaN];
    if (!int(offset) || !int(length) || offset < 0 || length < 1 || offset + length > stride) {
      throw bad(`field ${JSON.stringify(k.slice(0, 40))} is not [offset, length] inside a frame of ${stride}`);
    }
  }
}

/** Frame times (what replay seeks by and re-processing compares by) are finite. */
function checkFrames(m: RecordingManifest, frames: Float32Array): void {
  const stride = m.frames.stride;
  const t = timeOffset(m.frames.layout);
  for (let i = 0; i < m.frames.count; i++) {
    if (!Number.isFinite(frames[i * stride + t]!)) throw new RecordingFileError(`frame ${i} has no time (${frames[i * stride + t]})`, 'frames.f32');
  }
}
