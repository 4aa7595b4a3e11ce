// The one place Stream out reads pose frames: it turns a batch of pipeline frames into
// the relay's binary message (core-rs/crates/uip-relay/src/frame.rs, docs/stream.md).
// Per frame, little-endian f32: time (s, session clock), the pelvis in the world (m, y up:
// the model's `root_pos_m` plus its `pelvis_rest_m`, so the body stands where the avatar
// does), `pose_local_wxyz` (the 24 SMPL local rotations, w x y z). Frames without a pose
// (NaN, before the T-pose) are left out. Plain TypeScript: no DOM.
import { POSE } from '../../../generated/layout';
import { layoutRange, timeOffset, type FrameLayout } from '../../live-capture/shared/pipeline-config';

const ROT_LEN = POSE.fields.pose_local_wxyz.len;
const ROOT_LEN = POSE.fields.root_pos_m.len;

/** Floats per frame in a relay message. */
export const RELAY_FRAME_FLOATS = 1 + ROOT_LEN + ROT_LEN;
/** Frames one relay message may hold (uip_relay::frame::MAX_FRAMES_PER_MESSAGE). */
export const RELAY_MAX_FRAMES = 120;

/** The frames of `frames` (`count` frames of `layout.stride`) that carry a pose, as one
 * relay message; undefined when none does or the layout has no pose. */
export function relayMessage(frames: Float32Array, count: number, layout: FrameLayout, pelvisRestM: readonly number[]): Float32Array | undefined {
  const rot = layoutRange(layout, 'pose_local_wxyz');
  const root = layoutRange(layout, 'root_pos_m');
  if (!rot || !root || rot[1] !== ROT_LEN || root[1] !== ROOT_LEN) return undefined;
  const time = timeOffset(layout);
  const n = Math.min(count, RELAY_MAX_FRAMES);
  const out = new Float32Array(n * RELAY_FRAME_FLOATS);
  let k = 0;
  for (let i = count - n; i < count; i++) {
    const base = i * layout.stride;
    const pose = frames.subarray(base + rot[0], base + rot[0] + ROT_LEN);
    const rootM = Array.from(frames.subarray(base + root[0], base + root[0] + ROOT_LEN), (v, c) => v + (pelvisRestM[c] ?? 0));
    if (!pose.every(Number.isFinite) || !rootM.every(Number.isFinite) || !Number.isFinite(frames[base + time]!)) continue;
    const at = k * RELAY_FRAME_FLOATS;
    out[at] = frames[base + time]!;
    out.set(rootM, at + 1);
    out.set(pose, at + 1 + ROOT_LEN);
    k += 1;
  }
  return k === 0 ? undefined : out.subarray(0, k * RELAY_FRAME_FLOATS);
}
