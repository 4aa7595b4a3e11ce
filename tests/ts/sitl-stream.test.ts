// The firmware's protocol state machine, run as six virtual nodes (SITL), produces a
// gateway BLE stream; the browser's wasm core must decode every notification of it and
// range all 15 pairs from it.
import { readFileSync } from 'node:fs';
import { beforeAll, describe, expect, it } from 'vitest';
import init, { Pipeline, decodePackets } from '../../web/src/wasm/pkg/uip_wasm.js';

function records(bytes: Uint8Array): Uint8Array[] {
  const out: Uint8Array[] = [];
  let at = 0;
  while (at < bytes.length) {
    const n = bytes[at]! | (bytes[at + 1]! << 8);
    out.push(bytes.subarray(at + 2, at + 2 + n));
    at += 2 + n;
  }
  expect(at).toBe(bytes.length);
  return out;
}

beforeAll(async () => {
  await init({ module_or_path: readFileSync(new URL('../../web/src/wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) });
});

describe('SITL gateway stream through the wasm core', () => {
  const notes = records(new Uint8Array(readFileSync(new URL('../vectors/sitl-gateway.bin', import.meta.url))));

  it('decodes every notification as a gateway frame of valid packets', () => {
    expect(notes.length).toBeGreaterThan(40);
    const nodes = new Set<string>();
    for (const n of notes) {
      const packets = decodePackets(n) as { body: { kind: string; packets: { node: string }[] } }[];
      expect(packets).toHaveLength(1);
      expect(packets[0]!.body.kind).toBe('gateway');
      for (const inner of packets[0]!.body.packets) nodes.add(inner.node);
    }
    expect(nodes.size).toBe(6);
  });

  it('ranges every pair from it', () => {
    const p = new Pipeline('');
    // 2 s of stream, notifications spread evenly over it (the fixture stores no times).
    notes.forEach((n, i) => {
      const t = 50 + (i * 2000) / notes.length;
      p.push(n, t);
      p.poll(t);
    });
    const stats = JSON.parse(p.statsJson(2100));
    expect(Object.keys(stats.decode_errors)).toHaveLength(0);
    for (const pair of stats.pairs) {
      // ~48 rounds in 2 s, minus start-up and 5 % frame loss.
      expect(pair.ranges, `${pair.a}-${pair.b}`).toBeGreaterThan(30);
      expect(pair.raw_distance_m).toBeGreaterThan(0.1);
      expect(pair.raw_distance_m).toBeLessThan(2.2);
    }
    p.free();
  });

  it("fuses it at the nodes' own 104 Hz, with no rate setting", () => {
    const p = new Pipeline('');
    let frames = 0;
    notes.forEach((n, i) => {
      const t = 50 + (i * 2000) / notes.length;
      p.push(n, t);
      frames += p.poll(t);
      p.takeFrames();
    });
    const stats = JSON.parse(p.statsJson(2100));
    for (const node of stats.nodes) {
      // Learnt from the nodes' LSM6DSO time stamps (25 µs ticks on a ±20 ppm clock).
      expect(node.imu_rate_hz, node.name).toBeGreaterThan(104 * 0.995);
      expect(node.imu_rate_hz, node.name).toBeLessThan(104 * 1.005);
      expect(node.imu_before_rate, node.name).toBe(0);
    }
    // 60 Hz frames over the ~1.9 s after start-up.
    expect(frames).toBeGreaterThan(90);
    p.free();
  });
});
