import { describe, expect, it } from 'vitest';
import { POSE } from '../../../generated/layout';
import { RELAY_FRAME_FLOATS, relayMessage } from './relay-frames';

// A layout like the pipeline's: other quantities around the pose fields.
const ROT = POSE.fields.pose_local_wxyz.len;
const ROOT = POSE.fields.root_pos_m.len;
const layout = { stride: 7 + ROT + ROOT + 4, time_s: [0, 1] as [number, number], acc_mps2: [1, 6] as [number, number], pose_local_wxyz: [7, ROT] as [number, number], root_pos_m: [7 + ROT, ROOT] as [number, number] };
const rest = [0, 0.9, 0];

function frames(n: number): Float32Array {
  const f = new Float32Array(n * layout.stride);
  for (let k = 0; k < n; k++) {
    const b = k * layout.stride;
    f[b] = 10 + k / 60;
    for (let j = 0; j < 24; j++) f.set([1, 0, 0, 0], b + 7 + 4 * j);
    f[b + 7 + 4 * 18 + 2] = 0.5; // a value to find again
    f.set([0.1 * k, 0, -0.3], b + 7 + ROT);
  }
  return f;
}

describe('relayMessage', () => {
  it('packs time, the world pelvis (root plus the pelvis rest) and the 24 rotations of each frame', () => {
    const m = relayMessage(frames(3), 3, layout, rest)!;
    expect(m.length).toBe(3 * RELAY_FRAME_FLOATS);
    expect(m[RELAY_FRAME_FLOATS]).toBeCloseTo(10 + 1 / 60, 5);
    expect(Array.from(m.subarray(RELAY_FRAME_FLOATS + 1, RELAY_FRAME_FLOATS + 4))).toEqual(Array.from(new Float32Array([0.1, 0.9, -0.3])));
    expect(m[4 + 4 * 18 + 2]).toBe(0.5);
  });

  it('leaves out frames without a pose, and layouts without one', () => {
    const f = frames(3);
    f[layout.stride + 7] = Number.NaN; // frame 1: no pose yet
    const m = relayMessage(f, 3, layout, rest)!;
    expect(m.length).toBe(2 * RELAY_FRAME_FLOATS);
    expect(m[RELAY_FRAME_FLOATS]).toBeCloseTo(10 + 2 / 60, 5);
    expect(relayMessage(f, 3, { stride: layout.stride, time_s: [0, 1] }, rest)).toBeUndefined();
    const none = frames(1);
    none[7] = Number.NaN;
    expect(relayMessage(none, 1, layout, rest)).toBeUndefined();
  });
});
