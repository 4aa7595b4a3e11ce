// What the pose model adds to every pipeline frame, and the sidecar JSON that describes
// a shipped model (written by `python -m train.export`, public/models/<model>.json).
import type { FrameLayout } from '../../live-capture/shared/pipeline-config';

/** Quantities the worker appends to each frame when a pose model runs, with their lengths. */
export const POSE_FIELDS = [
  /** Local rotations of the 24 SMPL joints (viewer/shared/smpl.ts order), w x y z,
   * relative to the T-pose rest; the root's is the pelvis orientation in the world (y up). */
  ['pose_wxyz', 24 * 4],
  /** Pelvis position in the world, m, y up (the model's integrated translation plus the
   * standing pelvis height, so the body starts on the floor at the origin). */
  ['root_m', 3],
  /** Left, right foot contact probability. */
  ['contact_prob', 2],
] as const;

export type PoseField = (typeof POSE_FIELDS)[number][0];

/** `layout` with the pose quantities appended after its own `stride` floats. */
export function withPoseFields(layout: FrameLayout): FrameLayout {
  const out: FrameLayout = { ...layout };
  let at = layout.stride;
  for (const [name, len] of POSE_FIELDS) {
    out[name] = [at, len];
    at += len;
  }
  out.stride = at;
  return out;
}

/** The parts of the export sidecar (`train/export.py: sidecar`) the worker reads. */
export interface PoseModelSidecar {
  format: string;
  model: string;
  fps: number;
  input: { name: string; shape: [1, 'frames', number] };
  state: { name: string; shape: number[]; output: string; init: 'zeros' }[];
  outputs: { name: string; shape: number[] }[];
  joints: string[];
  params: number;
  licence: string;
  /** Pelvis rest position on the canonical body, m (the model's root position starts at 0). */
  pelvis_rest_m: [number, number, number];
}

export const SIDECAR_FORMAT = 'uip-pose-onnx/1';

/** Throws with what is wrong when `json` is not a sidecar this app can run. */
export function checkSidecar(json: unknown, url: string): PoseModelSidecar {
  const s = json as Partial<PoseModelSidecar>;
  const fail = (what: string) => {
    throw new Error(`pose model ${url}: ${what}`);
  };
  if (!s || typeof s !== 'object') fail('the sidecar is not a JSON object');
  if (s.format !== SIDECAR_FORMAT) fail(`format ${JSON.stringify(s.format)}, expected ${SIDECAR_FORMAT}`);
  if (!s.input || s.input.shape?.[1] !== 'frames' || s.input.shape?.[2] !== 87) fail('input is not (1, frames, 87): an export older than the multi-frame step');
  if (!Array.isArray(s.state) || s.state.some((x) => !x.name || !x.output || !Array.isArray(x.shape))) fail('bad state list');
  for (const name of ['pose_local_wxyz', 'root_pos_m', 'contact_prob']) {
    if (!s.outputs?.some((o) => o.name === name)) fail(`no output ${name}`);
  }
  if (s.joints?.length !== 24) fail('not 24 joints');
  if (!Array.isArray(s.pelvis_rest_m) || s.pelvis_rest_m.length !== 3) fail('no pelvis_rest_m');
  return s as PoseModelSidecar;
}
