// Messages between the live avatar on the page (client/live-avatar.ts) and its host in
// the avatar worker (render/avatar-host.ts), which draws into the page's canvas through
// an OffscreenCanvas. One way each, except `sample`, answered with its `id`. Live poses
// come to the host from the pipeline worker directly, through the MessagePort of a
// `port` message (the page never sees them on their way); a recording replayed on the
// page sends its poses the same way, as `poses`.
import { POSE } from '../../../generated/layout';
import { layoutRange, timeOffset, type FrameLayout } from '../../live-capture/shared/pipeline-config';
import type { Vec3 } from '../render/avatar-scene';

/** Poses for the render loop, oldest first (buffers transferred). */
export interface AvatarPoses {
  type: 'poses';
  /** `POSE.stride` floats per pose, in the core's pose layout (the model's outputs). */
  poses: Float32Array;
  /** Each pose's frame time, s (session clock). */
  timesS: Float32Array;
  /** Added to `root_pos_m` for the pelvis in the world (the model's `pelvis_rest_m`). */
  pelvisRestM: readonly number[];
}

/** The posed frames of `count` frames in `layout` as an `AvatarPoses` message (frames
 * without a pose, NaN, are left out); undefined when none has one or the layout carries
 * no pose. Reads the pose fields by name, so it takes live and recorded frames alike. */
export function packPoses(layout: FrameLayout, frames: Float32Array, count: number, pelvisRestM: readonly number[]): AvatarPoses | undefined {
  const fields = Object.keys(POSE.fields).map((name) => ({ src: layoutRange(layout, name), dst: POSE.fields[name as keyof typeof POSE.fields] }));
  const rot = layoutRange(layout, 'pose_local_wxyz');
  const root = layoutRange(layout, 'root_pos_m');
  if (!rot || !root || rot[1] !== POSE.fields.pose_local_wxyz.len || root[1] !== POSE.fields.root_pos_m.len) return undefined;
  const time = timeOffset(layout);
  const poses = new Float32Array(count * POSE.stride).fill(Number.NaN);
  const timesS = new Float32Array(count);
  let n = 0;
  for (let k = 0; k < count; k++) {
    const base = k * layout.stride;
    if (!Number.isFinite(frames[base + rot[0]]!) || !Number.isFinite(frames[base + root[0]]!)) continue;
    for (const { src, dst } of fields) {
      if (src && src[1] === dst.len) poses.set(frames.subarray(base + src[0], base + src[0] + dst.len), n * POSE.stride + dst.offset);
    }
    timesS[n] = frames[base + time]!;
    n += 1;
  }
  if (n === 0) return undefined;
  return n === count ? { type: 'poses', poses, timesS, pelvisRestM } : { type: 'poses', poses: poses.slice(0, n * POSE.stride), timesS: timesS.slice(0, n), pelvisRestM };
}

/** The fields of a pointer or wheel event that OrbitControls reads. */
export interface PointerFields {
  type: 'pointerdown' | 'pointermove' | 'pointerup' | 'pointercancel' | 'wheel' | 'contextmenu';
  pointerId: number;
  pointerType: string;
  button: number;
  clientX: number;
  clientY: number;
  pageX: number;
  pageY: number;
  deltaX: number;
  deltaY: number;
  deltaMode: number;
  ctrlKey: boolean;
  metaKey: boolean;
  shiftKey: boolean;
}

export interface StageSize {
  width: number;
  height: number;
  left: number;
  top: number;
  devicePixelRatio: number;
}

export type ToAvatar =
  | { type: 'init'; canvas: OffscreenCanvas | HTMLCanvasElement; glbUrl: string; size: StageSize }
  | { type: 'resize'; size: StageSize }
  | { type: 'pointer'; event: PointerFields }
  | AvatarPoses
  /** Where the pipeline worker posts its `poses` from now on (replaces the previous port). */
  | { type: 'port'; port: MessagePort }
  | { type: 'start' }
  /** Stop drawing and show the rest pose; `generation` tags the status that follows. */
  | { type: 'stop'; generation: number }
  | { type: 'follow'; on: boolean }
  | { type: 'sample'; id: number };

/** What the page shows of the render loop (and tests and the bench read). */
export interface AvatarStatus {
  /** The `stop` this status comes after: older ones are stale. */
  generation: number;
  /** Pose frames shown since the last stop. */
  poses: number;
  /** Time of the pose on show, s (session clock); NaN before the first. */
  drawnTimeS: number;
  /** Frames drawn in the last second. */
  fps: number;
  /** Share of those frames that showed a pose not shown before (smoothness), 0-1. */
  newPoseShare: number;
  /** Software rendering (lite scene). */
  lite: boolean;
}

export type FromAvatar =
  | { type: 'loaded'; lite: boolean }
  | { type: 'failed'; message: string }
  | ({ type: 'status' } & AvatarStatus)
  /** The joints on show (SMPL order, m) with the time of their pose, and the camera's position (m). */
  | ({ type: 'sample'; id: number } & AvatarSample);

export interface AvatarSample {
  drawnTimeS: number;
  joints: Vec3[];
  camera: Vec3;
}
