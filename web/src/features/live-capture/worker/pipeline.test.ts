// The worker API over the real wasm build (decodePackets) with the interim core.
import { readFileSync } from 'node:fs';
import { beforeAll, describe, expect, it } from 'vitest';
import init, * as wasm from '../../../wasm/pkg/uip_wasm.js';
import { packBatch } from '../shared/batch';
import { layoutRange, timeOffset } from '../shared/pipeline-config';
import type { CoreModule } from './core';
import { packetsPrefix } from './interim-core';
import { createPipelineApi } from './pipeline';

/** Packets to one notification's bytes: the Rust encoder (wasm), ready after beforeAll. */
const enc = { concat: (packets: unknown[]): Uint8Array => wasm.encodePackets(packets) };
const imu = (node: string, seq: number, ax = 0) => ({
  node,
  seq,
  body: { kind: 'imu', t0_us: seq * 20_000, accel_range_g: 16, gyro_range_dps: 2000, fifo_overflow: false, samples: [[0, ax, 0, 2048, 0, 0, 1000]] },
});
const status = (node: string, seq: number) => ({
  node,
  seq,
  body: { kind: 'status', battery_mv: 3700, battery_percent: 42, temperature_centi_c: 2550, firmware: '1.0.0', flags: 0b1000, uptime_ms: 1 },
});
const distances = (node: string, seq: number) => ({
  node,
  seq,
  body: { kind: 'uwb_distances', round: seq, ranges: [{ peer: 'pelvis', distance_mm: 612, quality: 255 }] },
});

let api: ReturnType<typeof createPipelineApi>;
/** The wasm module without `Pipeline`: these tests are about the interim core. */
let decodeOnly: CoreModule;
beforeAll(async () => {
  await init({ module_or_path: readFileSync(new URL('../../../wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) });
  decodeOnly = { decodePackets: wasm.decodePackets, protocolVersion: wasm.protocolVersion };
  api = createPipelineApi(async () => decodeOnly);
});

describe('pipeline worker API (interim core)', () => {
  it('counts packets per node through gateway frames, losses and duplicates', async () => {
    const opened = await api.open({ model_rate_hz: 60, body_height_m: 1.75 });
    expect(opened.coreKind).toBe('interim');
    const gw = (seq: number, packets: unknown[]) => ({ node: 'pelvis', seq, body: { kind: 'gateway', round: seq, packets } });
    const notes = [
      { bytes: enc.concat([gw(0, [imu('head', 0), imu('left_wrist', 0)])]), hostTimeMs: 1000 },
      { bytes: enc.concat([gw(1, [imu('head', 1), imu('left_wrist', 3)])]), hostTimeMs: 1020 }, // lw lost 1, 2
      { bytes: enc.concat([imu('head', 1)]), hostTimeMs: 1030 }, // duplicate
      { bytes: enc.concat([status('head', 0), distances('head', 0)]), hostTimeMs: 1040 },
    ];
    const r = await api.step(packBatch(notes, 0), 1100, true);
    const head = r.stats!.nodes.find((n) => n.name === 'head')!;
    const lw = r.stats!.nodes.find((n) => n.name === 'left_wrist')!;
    // IMU, UWB and status sequence numbers are tracked apart, as in uip-fusion.
    expect([head.packets, head.lost, head.duplicates, head.uwb_packets]).toEqual([2, 0, 1, 1]);
    expect([lw.packets, lw.lost]).toEqual([2, 2]);
    expect(head.battery_percent).toBe(42);
    expect(head.temperature_c).toBeCloseTo(25.5, 6);
    expect(head.flags).toBe(8);
    expect(head.firmware).toBe('1.0.0');
    expect(head.last_seen_ms).toBe(60); // an age: heard at 1040, now 1100
    const pair = r.stats!.pairs.find((p) => p.a === 'head' && p.b === 'pelvis')!;
    expect(pair.raw_distance_m).toBeCloseTo(0.612, 6);
    expect(pair.distance_m).toBeNull(); // no range filter in the interim core
    expect([pair.quality, pair.ranges, pair.age_ms]).toEqual([255, 1, 60]);
    // 60 Hz frames from the first push (1000 ms) to 1100 ms: 1000, 1016.7, ..., 1100.
    expect(r.frameCount).toBe(7);
  });

  it('frames hold the latest IMU sample in m/s² and rad/s, and distances in m', async () => {
    const { layout } = await api.open({ model_rate_hz: 50, body_height_m: 1.75 });
    const r = await api.step(packBatch([{ bytes: enc.concat([imu('head', 0, 1000), distances('head', 0)]), hostTimeMs: 0 }], 0), 0, false);
    expect(r.frameCount).toBe(1);
    expect(r.stats).toBeUndefined();
    const [ao] = layoutRange(layout, 'acc_mps2')!;
    const [go] = layoutRange(layout, 'gyr_rads')!;
    const [dof] = layoutRange(layout, 'raw_distance_m')!;
    const head = 4;
    // ±16 g: 0.488 mg/LSB; ±2000 dps: 70 mdps/LSB.
    expect(r.frames[ao + 3 * head]).toBeCloseTo(1000 * 0.488e-3 * 9.80665, 4);
    expect(r.frames[ao + 3 * head + 2]).toBeCloseTo(2048 * 0.488e-3 * 9.80665, 4);
    expect(r.frames[go + 3 * head + 2]).toBeCloseTo((1000 * 70e-3 * Math.PI) / 180, 5);
    expect(r.frames[dof + 14]).toBeCloseTo(0.612, 5); // (head, pelvis) is the last pair
    expect(Number.isNaN(r.frames[ao])).toBe(true); // left wrist never heard
    expect(r.frames[timeOffset(layout)]).toBe(0);
  });

  it('keeps the packets before a corrupt one and counts the error by code', async () => {
    await api.open({ model_rate_hz: 60, body_height_m: 1.75 });
    const good = enc.concat([imu('right_knee', 0)]);
    const bad = enc.concat([imu('right_knee', 1)]);
    bad[bad.length - 1]! ^= 0xff; // CRC
    const both = new Uint8Array([...good, ...bad]);
    expect(packetsPrefix(both, 1)).toEqual(good);
    const r = await api.step(packBatch([{ bytes: both, hostTimeMs: 5 }], 0), 5, true);
    const rk = r.stats!.nodes.find((n) => n.name === 'right_knee')!;
    expect(rk.packets).toBe(1);
    expect(r.stats!.decode_errors).toEqual({ bad_crc: 1 });
  });

  it('throws before open and refuses calibration with a reason', async () => {
    const fresh = createPipelineApi(async () => decodeOnly);
    await expect(fresh.step(packBatch([], 0), 0, false)).rejects.toThrow(/not open/);
    await fresh.open({ model_rate_hz: 60, body_height_m: 1.75 });
    const c = fresh.calibrate('still', 0, 1000);
    expect(c.step).toBe('still');
    if (!c.ok) expect(c.reason).toMatch(/fusion core/);
  });

  it('reports a wasm load failure as an error, and retries on the next open', async () => {
    let calls = 0;
    const flaky = createPipelineApi(async () => {
      if (calls++ === 0) throw new Error('404');
      return decodeOnly;
    });
    await expect(flaky.open({ model_rate_hz: 60, body_height_m: 1.75 })).rejects.toThrow(/failed to load: 404/);
    await expect(flaky.open({ model_rate_hz: 60, body_height_m: 1.75 })).resolves.toMatchObject({ protocolVersion: 1 });
  });
});

describe('core selection', () => {
  it('runs the wasm Pipeline as soon as the module exports it', async () => {
    const seen: string[] = [];
    class Pipeline {
      constructor(cfg: string) {
        seen.push(cfg);
      }
      push() {}
      poll() {
        return 1;
      }
      takeFrames() {
        return new Float32Array([0.5, 7]);
      }
      statsJson() {
        return '{"nodes":[],"pairs":[],"decode_errors":{}}';
      }
      calibrate(step: string) {
        return JSON.stringify({ ok: true, step });
      }
      free() {}
    }
    const withPipeline = createPipelineApi(async () => ({
      ...decodeOnly,
      Pipeline,
      frameLayout: () => '{"stride":2,"time_s":0,"distance_m":[1,1]}',
    }));
    const opened = await withPipeline.open({ model_rate_hz: 60, body_height_m: 1.8 });
    expect(opened.coreKind).toBe('pipeline');
    expect(JSON.parse(seen[0]!)).toEqual({ model_rate_hz: 60, body_height_m: 1.8 });
    const r = await withPipeline.step(packBatch([], 0), 0, true);
    expect([r.frameCount, r.stats?.nodes]).toEqual([1, []]);
    expect(withPipeline.calibrate('tpose', 0, 1)).toEqual({ ok: true, step: 'tpose' });
  });
});

describe('the wasm Pipeline through the worker API', () => {
  it('turns six nodes of gateway packets into frames and stats', async () => {
    if (!('Pipeline' in wasm)) return; // a build without the fusion pipeline
    const real = createPipelineApi(async () => wasm as unknown as CoreModule);
    const opened = await real.open({ model_rate_hz: 60, body_height_m: 1.75 });
    expect(opened.coreKind).toBe('pipeline');
    // 3 s of 100 Hz IMU from every node, 2 samples per 20 ms notification.
    const notes = [];
    const nodes = ['left_wrist', 'right_wrist', 'left_knee', 'right_knee', 'head', 'pelvis'];
    for (let k = 0; k < 150; k++) {
      const packets = nodes.map((node) => ({
        node,
        seq: k,
        body: { kind: 'imu', t0_us: 1_000_000 + k * 20_000, accel_range_g: 16, gyro_range_dps: 2000, fifo_overflow: false, samples: [[0, 0, 0, 2049, 0, 0, 0], [1000, 0, 0, 2049, 0, 0, 0]] },
      }));
      for (let g = 0; g < 6; g += 2) {
        notes.push({ bytes: enc.concat([{ node: 'pelvis', seq: 3 * k + g / 2, body: { kind: 'gateway', round: k, packets: packets.slice(g, g + 2) } }]), hostTimeMs: 20 + k * 20 });
      }
    }
    const r = await real.step(packBatch(notes, 0), 3020, true);
    expect(r.frameCount).toBeGreaterThan(100);
    expect(r.frames.length).toBe(r.frameCount * opened.layout.stride);
    const stats = r.stats!;
    expect(stats.nodes.map((n) => n.name)).toEqual(nodes);
    for (const n of stats.nodes) {
      expect(n.packets).toBe(150);
      expect(n.lost).toBe(0);
      expect(n.last_seen_ms).toBeLessThan(50);
      expect(n.imu_rate_hz).toBeGreaterThan(90);
    }
    expect(stats.pairs).toHaveLength(15);
    real.close();
  });
});
