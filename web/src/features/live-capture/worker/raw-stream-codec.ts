// The raw-stream container through the wasm core (`uip_proto::raw_stream`, the one
// implementation): the worker's side of `parseRawStream` / `encodeRawStream`.
import type { PackedRawRecords } from '../shared/raw-stream';

/** What the codec needs of the wasm module (`web/src/wasm/pkg/uip_wasm.js`). */
export interface RawStreamModule {
  parseRawStream(file: Uint8Array, allowTruncated: boolean, maxRecords?: number): {
    readonly length: number;
    bytes(): Uint8Array;
    lengths(): Uint32Array;
    timesUs(): Float64Array;
    links(): Uint8Array;
    free(): void;
  };
  encodeRawStream(bytes: Uint8Array, lengths: Uint32Array, timesUs: Float64Array, links: Uint8Array): Uint8Array;
  /** Largest file `parseRawStream` takes, bytes. */
  rawStreamMaxBytes(): number;
}

/** A malformed raw stream: the core's message says what is wrong and at which byte. */
export class RawStreamError extends Error {
  readonly code = 'raw_stream';
  constructor(message: string) {
    super(message);
    this.name = 'RawStreamError';
  }
}

const rethrow = (e: unknown): never => {
  const err = e as { code?: string; message?: string };
  if (err?.code === 'raw_stream') throw new RawStreamError(String(err.message));
  throw e;
};

/** Reads a raw stream file. Throws `RawStreamError` on a malformed one, one over the
 * core's size limit (before it is copied into wasm memory) or one with more than
 * `maxRecords` notifications; with `allowTruncated`, a file cut inside its last record
 * gives every whole record. */
export function parseRawStreamWith(mod: RawStreamModule, file: Uint8Array, allowTruncated = false, maxRecords?: number): PackedRawRecords {
  const limit = mod.rawStreamMaxBytes();
  if (file.length > limit) throw new RawStreamError(`raw stream: ${file.length} bytes exceeds the limit of ${limit / 2 ** 20} MiB`);
  let parsed: ReturnType<RawStreamModule['parseRawStream']>;
  try {
    parsed = mod.parseRawStream(file, allowTruncated, maxRecords);
  } catch (e) {
    return rethrow(e);
  }
  try {
    return { bytes: parsed.bytes(), lengths: parsed.lengths(), timesUs: parsed.timesUs(), links: parsed.links() };
  } finally {
    parsed.free();
  }
}

/** Writes records (times non-decreasing, 1–512 bytes each) as a raw stream file. */
export function encodeRawStreamWith(mod: RawStreamModule, records: PackedRawRecords): Uint8Array {
  try {
    return mod.encodeRawStream(records.bytes, records.lengths, records.timesUs, records.links);
  } catch (e) {
    return rethrow(e);
  }
}
