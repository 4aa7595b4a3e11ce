// The raw packet stream: BLE notifications exactly as received, with host times
// (docs/recording-format.md, "raw stream"). The container itself has one implementation,
// the Rust `uip_proto::raw_stream`, reached through the wasm core in the pipeline worker
// (`live-capture/worker/raw-stream-codec.ts`; the page asks the worker bridge's
// `parseRawStream` / `encodeRawStream`). This file holds only the shapes that cross the
// bridge and conversions between them. Pure: no DOM, no wasm.

/** Largest notification: one BLE attribute value. */
export const MAX_NOTIFICATION_BYTES = 512;
/** `link` of a notification that came over a gateway link or from an unknown link. */
export const LINK_GATEWAY = 255;
/** Format version the wasm core reads and writes (`uip_proto::raw_stream::VERSION`). */
export const RAW_STREAM_VERSION = 1;

/** One notification of a raw stream. */
export interface RawRecord {
  /** Host time of arrival, µs after the start of the recording. */
  timeUs: number;
  /** Node id (0-5) of the BLE link it came through, or `LINK_GATEWAY`. */
  link: number;
  /** The notification value as received (one or more whole packets). */
  bytes: Uint8Array;
}

/** Many records as four parallel arrays: what the wasm core reads and writes, and what
 * crosses the worker boundary (buffers transferred, no per-record objects). */
export interface PackedRawRecords {
  /** Every notification's bytes, concatenated. */
  bytes: Uint8Array;
  /** Byte length of each notification. */
  lengths: Uint32Array;
  /** Arrival time of each, µs after the start of the recording. */
  timesUs: Float64Array;
  /** Link of each (node id, or `LINK_GATEWAY`). */
  links: Uint8Array;
}

/** Whether `bytes` starts with the raw-stream magic, ASCII "UIPRAW" (a sniff for
 * choosing a reader; reading itself is the core's). */
export function looksLikeRawStream(bytes: Uint8Array): boolean {
  return bytes.length >= 8 && [0x55, 0x49, 0x50, 0x52, 0x41, 0x57].every((m, i) => bytes[i] === m);
}

export function packRecords(records: readonly RawRecord[]): PackedRawRecords {
  const total = records.reduce((n, r) => n + r.bytes.length, 0);
  const out: PackedRawRecords = {
    bytes: new Uint8Array(total),
    lengths: new Uint32Array(records.length),
    timesUs: new Float64Array(records.length),
    links: new Uint8Array(records.length),
  };
  let o = 0;
  records.forEach((r, i) => {
    out.bytes.set(r.bytes, o);
    o += r.bytes.length;
    out.lengths[i] = r.bytes.length;
    out.timesUs[i] = r.timeUs;
    out.links[i] = r.link;
  });
  return out;
}

/** Records of a packed set (each `bytes` a view into `packed.bytes`, not a copy). */
export function unpackRecords(packed: PackedRawRecords): RawRecord[] {
  const out: RawRecord[] = new Array(packed.lengths.length);
  let o = 0;
  for (let i = 0; i < packed.lengths.length; i++) {
    const n = packed.lengths[i]!;
    out[i] = { timeUs: packed.timesUs[i]!, link: packed.links[i]!, bytes: packed.bytes.subarray(o, o + n) };
    o += n;
  }
  return out;
}

/** Concatenates packed sets (chunks of one recording, in order). */
export function concatPacked(parts: readonly PackedRawRecords[]): PackedRawRecords {
  const sum = (f: (p: PackedRawRecords) => number) => parts.reduce((n, p) => n + f(p), 0);
  const out: PackedRawRecords = {
    bytes: new Uint8Array(sum((p) => p.bytes.length)),
    lengths: new Uint32Array(sum((p) => p.lengths.length)),
    timesUs: new Float64Array(sum((p) => p.lengths.length)),
    links: new Uint8Array(sum((p) => p.lengths.length)),
  };
  let ob = 0;
  let on = 0;
  for (const p of parts) {
    out.bytes.set(p.bytes, ob);
    out.lengths.set(p.lengths, on);
    out.timesUs.set(p.timesUs, on);
    out.links.set(p.links, on);
    ob += p.bytes.length;
    on += p.lengths.length;
  }
  return out;
}
