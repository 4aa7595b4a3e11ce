// The worker API over the real wasm build: the Rust Pipeline behind open / step /
// calibrate, its stats as the status panel reads them, and its frame layout checked
// against the one the TypeScript was generated from.
import { readFileSync } from 'node:fs';
import { beforeAll, describe, expect, it } from 'vitest';
import init, * as wasm from '../../../wasm/pkg/uip_wasm.js';
import { packBatch } from '../shared/batch';
import { FRAME, LAYOUT_JSON } from '../../../generated/layout';
import { CORE_FRAME_LAYOUT, timeOffset } from '../shared/pipeline-config';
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
beforeAll(async () => {
  await init({ module_or_path: readFileSync(new URL('../../../wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) });
  api = createPipelineApi(async () => wasm);
});

describe('pipeline worker API', () => {
  it('counts packets per node through gateway frames, losses and duplicates', async () => {
    const opened = await api.open({ model_rate_hz: 60, body_height_m: 1.75 });
    expect(opened.coreKind).toBe('pipeline');
    expect(opened.layout).toEqual(CORE_FRAME_LAYOUT);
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
    // IMU, UWB and status sequence numbers are tracked apart.
    expect([head.packets, head.lost, head.duplicates, head.uwb_packets]).toEqual([2, 0, 1, 1]);
    expect([lw.packets, lw.lost]).toEqual([2, 2]);
    expect(head.battery_percent).toBe(42);
    expect(head.temperature_c).toBeCloseTo(25.5, 6);
    expect(head.flags).toBe(8);
    expect(head.firmware).toBe('1.0.0');
    expect(head.last_seen_ms).toBeCloseTo(60, 6); // an age: heard at 1040, now 1100
    const pair = r.stats!.pairs.find((p) => p.a === 'head' && p.b === 'pelvis')!;
    expect(pair.raw_distance_m).toBeCloseTo(0.612, 6);
    expect(r.frames.length).toBe(r.frameCount * FRAME.stride);
  });

  it('keeps the packets before a corrupt one and counts the error by code', async () => {
    await api.open({ model_rate_hz: 60, body_height_m: 1.75 });
    const good = enc.concat([imu('right_knee', 0)]);
    const bad = enc.concat([imu('right_knee', 1)]);
    bad[bad.length - 1]! ^= 0xff; // CRC
    const r = await api.step(packBatch([{ bytes: new Uint8Array([...good, ...bad]), hostTimeMs: 5 }], 0), 5, true);
    const rk = r.stats!.nodes.find((n) => n.name === 'right_knee')!;
    expect(rk.packets).toBe(1);
    expect(r.stats!.decode_errors).toEqual({ bad_crc: 1 });
  });

  it('throws before open and refuses calibration with a reason', async () => {
    const fresh = createPipelineApi(async () => wasm);
    await expect(fresh.step(packBatch([], 0), 0, false)).rejects.toThrow(/not open/);
    await fresh.open({ model_rate_hz: 60, body_height_m: 1.75 });
    const c = fresh.calibrate('still', 0, 1000);
    expect(c.step).toBe('still');
    expect(c.ok).toBe(false);
    if (!c.ok) expect(c.reason).toMatch(/no data from the left_wrist node/);
  });

  it('reports a wasm load failure as an error, and retries on the next open', async () => {
    let calls = 0;
    const flaky = createPipelineApi(async () => {
      if (calls++ === 0) throw new Error('404');
      return wasm;
    });
    await expect(flaky.open({ model_rate_hz: 60, body_height_m: 1.75 })).rejects.toThrow(/failed to load: 404/);
    await expect(flaky.open({ model_rate_hz: 60, body_height_m: 1.75 })).resolves.toMatchObject({ protocolVersion: 1 });
  });

  it('refuses a wasm build whose frame layout is not the generated one', async () => {
    // One field a value longer, as a core changed after the TypeScript was generated would say.
    const other = JSON.parse(LAYOUT_JSON);
    other.frame.fields.at(-1).len += 1;
    other.frame.stride += 1;
    const stale = createPipelineApi(async () => ({ ...wasm, layoutJson: () => JSON.stringify(other) }));
    await expect(stale.open({ model_rate_hz: 60, body_height_m: 1.75 })).rejects.toThrow(/frame layout of this wasm build differs .* rebuild/);
    expect(wasm.layoutJson()).toBe(LAYOUT_JSON);
  });
});

describe('the wasm Pipeline through the worker API', () => {
  it('turns six nodes of gateway packets into frames and stats', async () => {
    const real = createPipelineApi(async () => wasm);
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
    // 60 Hz frames on the frame clock.
    const t = timeOffset(opened.layout);
    for (let k = 1; k < r.frameCount; k++) expect(r.frames[k * FRAME.stride + t]! - r.frames[(k - 1) * FRAME.stride + t]!).toBeCloseTo(1 / 60, 3);
    real.close();
  });
});
