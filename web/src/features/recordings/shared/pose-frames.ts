// The pose a recording's frames carry, read by name through the frame layout:
// `pose_local_wxyz` (the SMPL joints' local rotations relative to the T-pose rest, w x y
// z) and `root_pos_m` (the model's pelvis position, m, y up; plus the model's
// `pelvis_rest_m` it is the pelvis in the world, as ViewerClipFrame has it).
import { JOINTS, POSE } from '../../../generated/layout';
import { layoutRange, timeOffset, type FrameLayout } from '../../live-capture/shared/pipeline-config';

/** Values per frame of `PoseFrames.rotWxyz` (4 per joint). */
export const ROT_LEN = POSE.fields.pose_local_wxyz.len;
/** Values per frame of `PoseFrames.rootM`. */
export const ROOT_LEN = POSE.fields.root_pos_m.len;

export interface PoseFrames {
  count: number;
  /** Frames per second (from the frame times; the core's model rate). */
  fps: number;
  /** Frame times, s (the recording's frame clock). */
  timesS: Float64Array;
  /** count × `ROT_LEN` (a w x y z unit quaternion per joint, `JOINTS` order). */
  rotWxyz: Float64Array;
  /** count × `ROOT_LEN`: the pelvis in the world, m, y up. */
  rootM: Float64Array;
}

export class NoPoseError extends Error {
  constructor() {
    super('this recording has no pose (its frames carry no pose_local_wxyz/root_pos_m: it was captured without the pose model)');
    this.name = 'NoPoseError';
  }
}

export function hasPose(layout: FrameLayout): boolean {
  const r = layoutRange(layout, 'pose_local_wxyz');
  const t = layoutRange(layout, 'root_pos_m');
  return !!r && r[1] === ROT_LEN && !!t && t[1] === ROOT_LEN;
}

/** Reads the pose of every frame, the pelvis in the world (`root_pos_m` plus
 * `pelvisRestM`); rotations are renormalised (float32 storage). */
export function poseFrames(layout: FrameLayout, frames: Float32Array, pelvisRestM: readonly number[]): PoseFrames {
  if (!hasPose(layout)) throw new NoPoseError();
  const [ro] = layoutRange(layout, 'pose_local_wxyz')!;
  const [to] = layoutRange(layout, 'root_pos_m')!;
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
    rotWxyz: new Float64Array(count * ROT_LEN),
    rootM: new Float64Array(count * ROOT_LEN),
  };
  const tOff = timeOffset(layout);
  posed.forEach((src, f) => {
    const base = src * stride;
    out.timesS[f] = frames[base + tOff]!;
    for (let j = 0; j < JOINTS.length; j++) {
      const q = base + ro + j * 4;
      const [w, x, y, z] = [frames[q]!, frames[q + 1]!, frames[q + 2]!, frames[q + 3]!];
      const n = Math.hypot(w, x, y, z) || 1;
      out.rotWxyz.set([w / n, x / n, y / n, z / n], f * ROT_LEN + j * 4);
    }
    for (let k = 0; k < ROOT_LEN; k++) out.rootM[f * ROOT_LEN + k] = frames[base + to + k]! + (pelvisRestM[k] ?? 0);
  });
  if (count > 1) {
    const dt = (out.timesS[count - 1]! - out.timesS[0]!) / (count - 1);
    if (dt > 0) out.fps = Math.round(1 / dt);
  }
  return out;
}
