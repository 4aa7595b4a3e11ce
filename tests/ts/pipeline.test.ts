// The wasm Pipeline as the browser worker uses it: notifications in, 60 Hz frames out,
// stats and calibration answers as JSON, bad bytes counted rather than thrown.
import { readFileSync } from 'node:fs';
import { beforeAll, describe, expect, it } from 'vitest';
import init, { Pipeline, benchWorkload, layoutJson } from '../../web/src/wasm/pkg/uip_wasm.js';
import { FRAME, LAYOUT_JSON, MODEL_INPUT, SENSORS } from '../../web/src/generated/layout';

beforeAll(async () => {
  await init({ module_or_path: readFileSync(new URL('../../web/src/wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) });
});

describe('wasm Pipeline', () => {
  it('turns 10 s of six-node packets into 60 Hz frames', () => {
    expect(layoutJson()).toBe(LAYOUT_JSON);
    expect(FRAME.fields.model_input.len).toBe(MODEL_INPUT.stride);
    expect(SENSORS).toHaveLength(6);
    const layout = { stride: FRAME.stride, time_s: [FRAME.fields.time_s.offset] as const, model_input: [FRAME.fields.model_input.offset] as const };
    const w = benchWorkload(10);
    const p = new Pipeline('{"body_height_m": 1.8}');
    p.pushMany(w.bytes(), w.lengths(), w.hostTimesMs());
    const frames = p.takeFrames();
    expect(frames.length % layout.stride).toBe(0);
    const n = frames.length / layout.stride;
    expect(n).toBeGreaterThan(590);
    expect(n).toBeLessThanOrEqual(601);
    const times = Array.from({ length: n }, (_, i) => frames[i * layout.stride + layout.time_s[0]]!);
    for (let i = 1; i < n; i++) expect(times[i]! - times[i - 1]!).toBeCloseTo(1 / 60, 3);
    const last = frames.subarray((n - 1) * layout.stride, n * layout.stride);
    expect(Array.from(last.subarray(layout.model_input[0], layout.model_input[0] + MODEL_INPUT.stride)).every(Number.isFinite)).toBe(true);
    const stats = JSON.parse(p.statsJson(10_500));
    expect(stats.nodes).toHaveLength(6);
    for (const node of stats.nodes) {
      expect(node.lost).toBe(0);
      expect(node.imu_rate_hz).toBeGreaterThan(95);
    }
    expect(stats.pairs).toHaveLength(15);
    expect(stats.pairs.every((pair: { accepted: number }) => pair.accepted > 100)).toBe(true);
    p.free();
  });

  it('counts malformed notifications instead of throwing', () => {
    const p = new Pipeline('');
    p.push(new Uint8Array([0x55, 0x01, 0x01]), 0);
    p.push(new Uint8Array(40).fill(0xff), 1);
    const stats = JSON.parse(p.statsJson(2));
    expect(stats.decode_errors).toEqual({ truncated: 1, bad_magic: 1 });
    p.free();
  });

  it('rejects bad configuration and answers calibration with a reason', () => {
    expect(() => new Pipeline('{"body_height_m": 7}')).toThrow(/body height/);
    expect(() => new Pipeline('{"bogus": 1}')).toThrow(/unknown field/);
    const p = new Pipeline('');
    const answer = JSON.parse(p.calibrate('still', 0, 2000));
    expect(answer.ok).toBe(false);
    expect(answer.reason).toMatch(/no data from the left_wrist node/);
    expect(JSON.parse(p.calibrate('jump', 0, 1)).ok).toBe(false);
    p.free();
  });
});
