// Messages between the live avatar on the page (client/live-avatar.ts) and its host in
// the avatar worker (render/avatar-host.ts), which draws into the page's canvas through
// an OffscreenCanvas. One way each, except `sample`, answered with its `id`.
import type { Vec3 } from '../render/avatar-scene';

/** Floats per queued pose: 24 wxyz rotations, the root position (m), the frame's time (s). */
export const POSE_STRIDE = 96 + 3 + 1;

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
  /** `POSE_STRIDE` floats per pose, oldest first (buffer transferred). */
  | { type: 'poses'; poses: Float32Array }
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
