// The committed demo stream (public/demo/cmu-02_01.uipraw.gz, made by the Rust simulator
// through `python -m train.demo_stream`) parses as a raw stream with the core's reader (through the worker codec),
// every notification decodes with the wasm core, and the wasm Pipeline turns it into
// 60 Hz frames with every pair ranged.
import { readFileSync } from 'node:fs';
import { gunzipSync } from 'node:zlib';
import { beforeAll, describe, expect, it } from 'vitest';
import init, { Pipeline, decodePackets } from '../../web/src/wasm/pkg/uip_wasm.js';
import { FRAME } from '../../web/src/generated/layout';
import { MAX_NOTIFICATION_BYTES, type RawRecord } from '../../web/src/features/live-capture/shared/raw-stream';
import { loadRawStreamCodec } from '../support/raw-stream-codec';

const demo = new URL('../../public/demo/', import.meta.url);
const index = JSON.parse(readFileSync(new URL('index.json', demo), 'utf8')) as {
  streams: { file: string; duration_s: number }[];
};
const first = index.streams[0]!;

type Packet = { node: string; body: { kind: string; packets?: Packet[] } };

let records: RawRecord[] = [];
beforeAll(async () => {
  await init({ module_or_path: readFileSync(new URL('../../web/src/wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) });
  const codec = await loadRawStreamCodec();
  records = codec.parse(new Uint8Array(gunzipSync(readFileSync(new URL(first.file, demo)))));
});

describe('demo stream', () => {

  it('is the simulator’s CMU 02_01 walk, listed first in index.json', () => {
    expect(first.file).toBe('cmu-02_01.uipraw.gz');
    expect(records.length).toBeGreaterThan(100);
  });

  it('lasts index.json’s duration and every notification decodes, covering all six nodes', () => {
    expect(records.at(-1)!.timeUs / 1e6).toBeCloseTo(first.duration_s, 1);
    const nodes = new Set<string>();
    const add = (p: Packet) => (nodes.add(p.node), p.body.packets?.forEach(add));
    for (const r of records) {
      expect(r.bytes.length).toBeLessThanOrEqual(MAX_NOTIFICATION_BYTES);
      const packets = decodePackets(r.bytes) as Packet[];
      expect(packets.length).toBeGreaterThan(0);
      for (const p of packets) (p.body.kind === 'gateway' ? p.body.packets!.forEach(add) : add(p));
    }
    expect([...nodes].sort()).toEqual(['head', 'left_knee', 'left_wrist', 'pelvis', 'right_knee', 'right_wrist']);
  });

  it('gives 60 Hz frames with all 15 pairs ranged through the wasm Pipeline', () => {
    const layout = { stride: FRAME.stride, time_s: [FRAME.fields.time_s.offset] as const };
    const p = new Pipeline(JSON.stringify({ model_rate_hz: 60, body_height_m: 1.75 }));
    const chunks: Float32Array[] = [];
    for (const r of records) {
      const t = 1000 + r.timeUs / 1000;
      p.push(r.bytes, t);
      p.poll(t);
      chunks.push(p.takeFrames());
    }
    const endMs = 1000 + records.at(-1)!.timeUs / 1000;
    p.poll(endMs + 200);
    chunks.push(p.takeFrames());
    const frames = chunks.flatMap((c) => Array.from(c));
    expect(frames.length % layout.stride).toBe(0);
    const n = frames.length / layout.stride;
    expect(n).toBeGreaterThan(0.8 * 60 * first.duration_s);
    const times = Array.from({ length: n }, (_, i) => frames[i * layout.stride + layout.time_s[0]]!);
    for (let i = 1; i < n; i++) expect(times[i]! - times[i - 1]!).toBeCloseTo(1 / 60, 3);
    const stats = JSON.parse(p.statsJson(endMs));
    expect(Object.keys(stats.decode_errors)).toHaveLength(0);
    expect(stats.pairs).toHaveLength(15);
    for (const pair of stats.pairs) {
      expect(pair.ranges, `${pair.a}-${pair.b}`).toBeGreaterThan(50);
      expect(pair.raw_distance_m).toBeGreaterThan(0.05);
      expect(pair.raw_distance_m).toBeLessThan(2.2);
    }
    p.free();
  });
});
