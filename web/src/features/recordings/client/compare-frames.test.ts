import { describe, expect, it } from 'vitest';
import type { FrameLayout } from '../../live-capture/shared/pipeline-config';
import { compareFrames } from './reprocess';

/** 60 Hz frames of one scalar `x = f(t)`, the frame clock starting at `startMs`. */
function frames(startMs: number, n: number, f: (tMs: number) => number) {
  const layout = { stride: 2, time_s: 0, x: [1, 1] } as unknown as FrameLayout;
  const data = new Float32Array(2 * n);
  for (let i = 0; i < n; i++) {
    const t = startMs + (1000 * i) / 60;
    data[2 * i] = t / 1000;
    data[2 * i + 1] = f(t);
  }
  return { layout, frames: data, offsetMs: 0 };
}

describe('compareFrames', () => {
  it('pairs every frame of two 60 Hz clocks out of phase by 7 ms, and measures the difference', () => {
    const slow = (t: number) => Math.sin(t / 1000);
    const a = frames(0, 120, slow);
    const b = frames(7, 120, (t) => slow(t) + 0.5);
    const [x] = compareFrames(a, b);
    expect(x!.name).toBe('x');
    expect(x!.pairs).toBeGreaterThanOrEqual(119);
    expect(x!.rms).toBeGreaterThan(0.49);
    expect(x!.rms).toBeLessThan(0.51);
  });

  it('pairs nothing when the recordings do not overlap in time', () => {
    const [x] = compareFrames(frames(0, 60, () => 1), frames(5000, 60, () => 1));
    expect(x!.pairs).toBe(0);
    expect(Number.isNaN(x!.rms)).toBe(true);
  });
});
