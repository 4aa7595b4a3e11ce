// Hostile recording files for the hostile-input suites (tests/ts/hostile-recordings.test.ts
// in Node, tests/browser/hostile-files.test.mjs in Chromium) and the fuzz run: a zip
// writer that can lie (sizes, checksums, extra entries), zip bombs built in milliseconds
// (deflate blocks of zeros repeated, never a gigabyte in memory), and the committed
// browser-made recording as the valid starting point. Plain JavaScript so both Node's
// test runner and vitest import it.
import { readFileSync } from 'node:fs';
import { constants, crc32, deflateRawSync, inflateRawSync } from 'node:zlib';

const MiB = 2 ** 20;

/** The committed recording (tests/fixtures/browser-made.uiprec): 341 notifications of the
 * demo stream, 86 pose frames. */
export const FIXTURE = new Uint8Array(readFileSync(new URL('../fixtures/browser-made.uiprec', import.meta.url)));

/** The entries of a zip as {name, data (inflated)}, read with Node's zlib (not the app's reader). */
export function unzip(zip) {
  const view = new DataView(zip.buffer, zip.byteOffset, zip.byteLength);
  const out = {};
  let at = 0;
  while (at + 30 <= zip.length && view.getUint32(at, true) === 0x04034b50) {
    const method = view.getUint16(at + 8, true);
    const compressed = view.getUint32(at + 18, true);
    const nameLength = view.getUint16(at + 26, true);
    const extra = view.getUint16(at + 28, true);
    const name = new TextDecoder().decode(zip.subarray(at + 30, at + 30 + nameLength));
    const start = at + 30 + nameLength + extra;
    const data = zip.subarray(start, start + compressed);
    out[name] = method === 8 ? new Uint8Array(inflateRawSync(data)) : data.slice();
    at = start + compressed;
  }
  return out;
}

/** An entry given as its content (deflated here), or as a ready deflate stream with the
 * size and CRC it inflates to; `size`/`crc` override what the directory declares. */
function entryOf(e) {
  if (e.deflated) return { name: e.name, method: 8, body: e.deflated, size: e.size, crc: e.crc };
  const data = e.data;
  const stored = e.method === 0;
  return {
    name: e.name,
    method: stored ? 0 : 8,
    body: stored ? data : deflateRawSync(data, { level: 6 }),
    size: e.size ?? data.length,
    crc: e.crc ?? crc32(data),
  };
}

/** Method, CRC, sizes and name length of entry `e`: the run of fields that a local
 * header (from byte 8) and a central directory record (from byte 10) share. */
function writeEntryFields(header, at, e, nameLength) {
  header.writeUInt16LE(e.method, at);
  header.writeUInt32LE(e.crc >>> 0, at + 6);
  header.writeUInt32LE(e.body.length, at + 10);
  header.writeUInt32LE(e.size >>> 0, at + 14);
  header.writeUInt16LE(nameLength, at + 18);
}

/** A zip of `entries` ({name, data} or {name, deflated, size, crc}), as a recording
 * writer would make it, except for whatever the entries lie about. */
export function zip(entries) {
  const parts = [];
  const central = [];
  let offset = 0;
  for (const raw of entries) {
    const e = entryOf(raw);
    const name = Buffer.from(e.name);
    const local = Buffer.alloc(30);
    local.writeUInt32LE(0x04034b50, 0);
    local.writeUInt16LE(20, 4);
    writeEntryFields(local, 8, e, name.length);
    parts.push(local, name, e.body);
    const dir = Buffer.alloc(46);
    dir.writeUInt32LE(0x02014b50, 0);
    dir.writeUInt16LE(20, 4);
    dir.writeUInt16LE(20, 6);
    writeEntryFields(dir, 10, e, name.length);
    dir.writeUInt32LE(offset, 42);
    central.push(dir, name);
    offset += 30 + name.length + e.body.length;
  }
  const dirBytes = Buffer.concat(central);
  const end = Buffer.alloc(22);
  end.writeUInt32LE(0x06054b50, 0);
  end.writeUInt16LE(entries.length, 8);
  end.writeUInt16LE(entries.length, 10);
  end.writeUInt32LE(dirBytes.length, 12);
  end.writeUInt32LE(offset, 16);
  return new Uint8Array(Buffer.concat([...parts, dirBytes, end]));
}

/** A deflate stream of `bytes` zeros (a multiple of 1 MiB) without holding them: one MiB
 * compressed with a full flush (byte-aligned, no back-references across it), repeated,
 * then an empty final block. About 1 KiB per MiB. Returns {deflated, size, crc}. */
export function zerosDeflated(bytes) {
  const mib = Buffer.alloc(MiB);
  const block = deflateRawSync(mib, { finishFlush: constants.Z_FULL_FLUSH });
  const n = Math.ceil(bytes / MiB);
  let crc = 0;
  for (let i = 0; i < n; i++) crc = crc32(mib, crc);
  const deflated = Buffer.concat([...Array.from({ length: n }, () => block), Buffer.from([0x03, 0x00])]);
  return { deflated, size: n * MiB, crc };
}

/** A gzip file of `bytes` zeros (a gzip bomb), built the same way. */
export function gzipBomb(bytes) {
  const { deflated, size, crc } = zerosDeflated(bytes);
  const head = Buffer.from([0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 255]);
  const tail = Buffer.alloc(8);
  tail.writeUInt32LE(crc >>> 0, 0);
  tail.writeUInt32LE(size >>> 0, 4);
  return new Uint8Array(Buffer.concat([head, deflated, tail]));
}

/** The fixture's entries, its manifest parsed. */
export function fixtureParts() {
  const entries = unzip(FIXTURE);
  return { manifest: JSON.parse(new TextDecoder().decode(entries['manifest.json'])), raw: entries['raw.uipraw'], frames: entries['frames.f32'] };
}

/** A recording from parts, with the manifest's counts and checksums made to match
 * (so only what a test changes is wrong). */
export function recording({ manifest, raw, frames }, { fixCounts = true, extra = [] } = {}) {
  const m = structuredClone(manifest);
  if (fixCounts) {
    m.raw.crc32 = crc32(raw);
    m.frames.crc32 = crc32(frames);
    m.frames.count = frames.length / 4 / m.frames.stride;
  }
  return zip([
    { name: 'manifest.json', data: Buffer.from(JSON.stringify(m)) },
    { name: 'raw.uipraw', data: raw },
    { name: 'frames.f32', data: frames },
    ...extra,
  ]);
}

/** A raw stream of `n` notifications of `length` bytes, `dtUs` apart. */
export function rawStream(n, dtUs = 0, length = 1) {
  const out = Buffer.alloc(8 + (7 + length) * n);
  out.write('UIPRAW', 0, 'latin1');
  out[6] = 1;
  for (let i = 0; i < n; i++) {
    const at = 8 + (7 + length) * i;
    out.writeUInt32LE(dtUs, at);
    out[at + 4] = 255;
    out.writeUInt16LE(length, at + 5);
    out.fill(0x55, at + 7, at + 7 + length);
  }
  return new Uint8Array(out);
}

/** The freeze file: a calibration entry without `end_ms`. */
export function freezeFile() {
  const p = fixtureParts();
  p.manifest.calibration = [{ step: 'tpose', start_ms: 1000, ok: true }];
  return recording(p);
}

/** The recording with its raw stream's records stretched by two 71-minute gaps
 * (raw stream times only: the manifest's duration says so too). */
export function gapFile() {
  const p = fixtureParts();
  const raw = Buffer.from(p.raw);
  // Records start at byte 8; put the gaps before the 100th and the 200th.
  let at = 8;
  for (let i = 0; i < 341 && at < raw.length; i++) {
    if (i === 100 || i === 200) raw.writeUInt32LE(0xffffffff, at);
    at += 7 + raw.readUInt16LE(at + 5);
  }
  p.raw = new Uint8Array(raw);
  p.manifest.duration_s += (2 * 0xffffffff) / 1e6;
  return recording(p);
}
