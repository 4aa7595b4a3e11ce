// The raw stream as the app reads and writes it: through the wasm core
// (`uip_proto::raw_stream`, the one implementation) via the worker-side codec, checked
// byte for byte against docs/recording-format.md.
import { beforeAll, describe, expect, it } from 'vitest';
import { loadRawStreamCodec } from '../../../../../tests/support/raw-stream-codec';
import { RawStreamError } from '../worker/raw-stream-codec';
import { concatPacked, LINK_GATEWAY, looksLikeRawStream, packRecords, unpackRecords } from './raw-stream';

const records = [
  { timeUs: 0, link: 0, bytes: Uint8Array.of(1, 2, 3) },
  { timeUs: 1500, link: LINK_GATEWAY, bytes: new Uint8Array(512).fill(7) },
  { timeUs: 1500, link: 5, bytes: Uint8Array.of(9) },
];

let codec: Awaited<ReturnType<typeof loadRawStreamCodec>>;
beforeAll(async () => {
  codec = await loadRawStreamCodec();
});

describe('raw stream (wasm core)', () => {
  it('round-trips records', () => {
    expect(codec.parse(codec.encode(records))).toEqual(records);
  });

  it('writes the documented layout byte for byte (docs/recording-format.md)', () => {
    // Header, then per record: u32 LE time since the previous record (µs), u8 link,
    // u16 LE length, the notification's bytes.
    const expected = [
      ...[0x55, 0x49, 0x50, 0x52, 0x41, 0x57, 1, 0],
      ...[0, 0, 0, 0, 0, 3, 0, 1, 2, 3],
      ...[0xdc, 0x05, 0, 0, 0xff, 0x00, 0x02, ...new Array(512).fill(7)],
      ...[0, 0, 0, 0, 5, 1, 0, 9],
    ];
    expect(Array.from(codec.encode(records))).toEqual(expected);
  });

  it('starts with the magic and version', () => {
    const empty = codec.encode([]);
    expect(Array.from(empty)).toEqual([0x55, 0x49, 0x50, 0x52, 0x41, 0x57, 1, 0]);
    expect(looksLikeRawStream(empty)).toBe(true);
    expect(looksLikeRawStream(Uint8Array.of(1, 2, 3))).toBe(false);
  });

  it('rejects a bad magic, a newer version, a cut record and a corrupt length, saying where', () => {
    const good = codec.encode(records);
    expect(() => codec.parse(good.slice(1))).toThrow(RawStreamError);
    expect(() => codec.parse(good.slice(1))).toThrow(/bad magic/);
    const v2 = good.slice();
    v2[6] = 2;
    expect(() => codec.parse(v2)).toThrow(/unsupported version 2/);
    expect(() => codec.parse(good.slice(0, -1))).toThrow(/cut short/);
    const bad = good.slice();
    bad[8 + 6] = 0xff; // high byte of the first record's length: 0xff03 bytes
    expect(() => codec.parse(bad, true)).toThrow(/at byte 8: 65283 bytes exceeds 512/);
  });

  it('recovers the whole records of a truncated file on request', () => {
    const cut = codec.encode(records).slice(0, -1);
    expect(codec.parse(cut, true)).toEqual(records.slice(0, 2));
  });

  it('skips reserved zero-length records', () => {
    const bytes = codec.encode(records.slice(0, 1));
    const withEmpty = new Uint8Array([...bytes, 10, 0, 0, 0, 0, 0, 0]);
    expect(codec.parse(withEmpty)).toEqual(records.slice(0, 1));
  });

  it('refuses out-of-order and oversized records', () => {
    const at = (timeUs: number, n = 1) => ({ timeUs, link: 0, bytes: new Uint8Array(n).fill(1) });
    expect(() => codec.encode([at(10), at(5)])).toThrow(/goes back in time/);
    expect(() => codec.encode([at(20, 513)])).toThrow(/513 bytes/);
    expect(() => codec.encode([at(0), at(2 ** 32 + 1)])).toThrow(/71 minutes/);
  });

  it('packs, unpacks and concatenates records without changing them', () => {
    const packed = concatPacked([packRecords(records.slice(0, 1)), packRecords(records.slice(1))]);
    expect(unpackRecords(packed)).toEqual(records);
  });
});
