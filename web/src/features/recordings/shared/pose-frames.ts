// The pose a recording's frames carry, read by name through the frame layout:
// `pose_wxyz` (24 SMPL joints' local rotations relative to the T-pose rest, w x y z) and
// `root_m` (pelvis world position, metres, y up), as ViewerClipFrame has them.
import { layoutRange, timeOffset, type FrameLayout } from '../../live-capture/shared/pipeline-config';
import { SMPL_JOINTS } from '../../viewer/shared/smpl';

export interface PoseFrames {
  count: number;
  /** Frames per second (from the frame times; the core's model rate). */
  fps: number;
  /** Frame times, s (the recording's frame clock). */
  timesS: Float64Array;
  /** count × 24 × 4, w x y z, unit. */
  rotWxyz: Float64Array;
  /** count × 3, metres. */
  rootM: Float64Array;
}

export class NoPoseError extends Error {
  constructor() {
    super('this recording has no pose (its frames carry no pose_wxyz/root_m: it was captured without the pose model)');
    this.name = 'NoPoseError';
  }
}

export function hasPose(layout: FrameLayout): boolean {
  const r = layoutRange(layout, 'pose_wxyz');
  const t = layoutRange(layout, 'root_m');
  return !!r && r[1] === SMPL_JOINTS.length * 4 && !!t && t[1] === 3;
}

/** Reads the pose of every frame; rotations are renormalised (float32 storage). */
export function poseFrames(layout: FrameLayout, frames: Float32Array): PoseFrames {
  if (!hasPose(layout)) throw new NoPoseError();
  const [ro] = layoutRange(layout, 'pose_wxyz')!;
  const [to] = layoutRange(layout, 'root_m')!;
  const stride = layout.stride;
  const all = Math.floor(frames.length / stride);
  // Frames without a pose (NaN: before the T-pose calibration, or a node stale) are not
  // motion: they are left out, so exports and replays hold only posed frames.
  const posed: number[] = [];
  for (let f = 0; f < all; f++) if (Number.isFinite(frames[f * stride + ro]!) && Number.isFinite(frames[f * stride + to]!)) posed.push(f);
  if (posed.length === 0 && all > 0) throw new NoPoseError();
  const count = posed.length;
  const out: PoseFrames = {
    count,
    fps: 60,
    timesS: new Float64Array(count),
    rotWxyz: new Float64Array(count * 96),
    rootM: new Float64Array(count * 3),
  };
  const tOff = timeOffset(layout);
  posed.forEach((src, f) => {
    const base = src * stride;
    out.timesS[f] = frames[base + tOff]!;
    for (let j = 0; j < 24; j++) {
      const q = base + ro + j * 4;
      const [w, x, y, z] = [frames[q]!, frames[q + 1]!, frames[q + 2]!, frames[q + 3]!];
      const n = Math.hypot(w, x, y, z) || 1;
      out.rotWxyz.set([w / n, x / n, y / n, z / n], f * 96 + j * 4);
    }
    for (let k = 0; k < 3; k++) out.rootM[f * 3 + k] = frames[base + to + k]!;
  });
  if (count > 1) {
    const dt = (out.timesS[count - 1]! - out.timesS[0]!) / (count - 1);
    if (dt > 0) out.fps = Math.round(1 / dt);
  }
  return out;
}
