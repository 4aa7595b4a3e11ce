// What the pose model adds to every pipeline frame, and the sidecar JSON that describes
// a shipped model (written by `python -m train.export`, public/models/<model>.json).
// The layouts come from the core (generated/layout.ts); the sidecar is checked against
// them when the model loads, so a model exported for another layout never runs.
import { JOINTS, MODEL_INPUT, PAIRS, POSE, SENSORS } from '../../../generated/layout';
import { DISTANCE_FILTERS, layoutEntries, type DistanceFilter, type FrameLayout } from '../../live-capture/shared/pipeline-config';

export type PoseField = keyof typeof POSE.fields;

/** `layout` with the pose quantities (`POSE`, the ONNX outputs' names) appended after its own `stride` floats. */
export function withPoseFields(layout: FrameLayout): FrameLayout {
  return { ...layout, ...layoutEntries(POSE, layout.stride), stride: layout.stride + POSE.stride };
}

/** A layout entry of the sidecar's `input.layout`. */
export interface SidecarField {
  name: string;
  offset: number;
  len: number;
}

/** The parts of the export sidecar (`train/export.py: sidecar`) the worker reads. */
export interface PoseModelSidecar {
  format: string;
  model: string;
  fps: number;
  input: { name: string; shape: [1, 'frames', number]; layout: SidecarField[]; sensors: string[]; pairs: [number, number][] };
  state: { name: string; shape: number[]; output: string; init: 'zeros' }[];
  outputs: { name: string; shape: (number | string)[] }[];
  joints: string[];
  params: number;
  licence: string;
  /** Pelvis rest position on the canonical body, m (the model's root position starts at 0). */
  pelvis_rest_m: [number, number, number];
  /** The distance filter of the model's training data; absent: 'pairs' (exports before the
   * body filter). The core must fuse the ranges the same way. */
  distance_filter?: DistanceFilter;
}

export const SIDECAR_FORMAT = 'uip-pose-onnx/1';

const same = (a: readonly unknown[], b: readonly unknown[]) => a.length === b.length && a.every((x, i) => x === b[i]);

/** Throws with what is wrong when `json` is not a sidecar this app can run: another
 * format, or an input or output layout that differs from the core's (`MODEL_INPUT`,
 * `POSE`, sensor, pair and joint order). */
export function checkSidecar(json: unknown, url: string): PoseModelSidecar {
  const s = json as Partial<PoseModelSidecar>;
  const fail = (what: string): never => {
    throw new Error(`pose model ${url}: ${what}`);
  };
  if (!s || typeof s !== 'object') fail('the sidecar is not a JSON object');
  if (s.format !== SIDECAR_FORMAT) fail(`format ${JSON.stringify(s.format)}, expected ${SIDECAR_FORMAT}`);
  const input = s.input;
  if (!input || input.shape?.[1] !== 'frames') fail('input is not (1, frames, n): an export older than the multi-frame step');
  if (input!.shape[2] !== MODEL_INPUT.stride) fail(`input has ${input!.shape[2]} values per frame, the core's model input ${MODEL_INPUT.stride}`);
  if (!Array.isArray(input!.layout)) fail('input.layout is missing: the sidecar does not say what its input values are');
  const core = Object.entries(MODEL_INPUT.fields).map(([name, f]) => ({ name, offset: f.offset, len: f.len }));
  const theirs = input!.layout.map((f) => ({ name: f?.name, offset: f?.offset, len: f?.len }));
  const show = (l: { name: unknown; offset: unknown; len: unknown }[]) => l.map((f) => `${String(f.name)} [${String(f.offset)}, ${String(f.len)}]`).join(', ');
  if (show(theirs) !== show(core)) {
    fail(`input layout ${show(theirs)} differs from the core's model input ${show(core)} (export the model again from this core)`);
  }
  // train/export.py may write each sensor by its initials (`lw` for `left_wrist`).
  const initials = SENSORS.map((n) => (n.includes('_') ? n.split('_').map((w) => w[0]).join('') : n));
  if (!Array.isArray(input!.sensors) || !(same(input!.sensors, SENSORS) || same(input!.sensors, initials))) {
    fail(`input sensors ${JSON.stringify(input!.sensors)}, the core's ${JSON.stringify(SENSORS)}`);
  }
  const pairNames = Array.isArray(input!.pairs) ? input!.pairs.map((p) => (Array.isArray(p) ? p.map((i) => SENSORS[i] ?? '?').join('-') : '?')) : [];
  const corePairs = PAIRS.map((p) => p.join('-'));
  if (!same(pairNames, corePairs)) fail(`input pairs ${pairNames.join(', ')}, the core's ${corePairs.join(', ')}`);
  if (!Array.isArray(s.state) || s.state.some((x) => !x.name || !x.output || !Array.isArray(x.shape))) fail('bad state list');
  for (const [name, f] of Object.entries(POSE.fields)) {
    const out = s.outputs?.find((o) => o.name === name);
    if (!out || !Array.isArray(out.shape)) fail(`no output ${name}`);
    // (1, frames, ...): one frame's values have the field's shape.
    const perFrame = out!.shape.slice(2);
    if (out!.shape[1] !== 'frames' || !same(perFrame, f.shape)) {
      fail(`output ${name} has shape ${JSON.stringify(out!.shape)}, the core's pose layout ${JSON.stringify(f.shape)} per frame`);
    }
  }
  if (!Array.isArray(s.joints) || !same(s.joints, JOINTS)) fail(`joints ${JSON.stringify(s.joints)}, the core's ${JSON.stringify(JOINTS)}`);
  if (!Array.isArray(s.pelvis_rest_m) || s.pelvis_rest_m.length !== 3 || !s.pelvis_rest_m.every(Number.isFinite)) fail('no pelvis_rest_m');
  if (s.distance_filter !== undefined && !DISTANCE_FILTERS.includes(s.distance_filter)) {
    fail(`distance_filter ${JSON.stringify(s.distance_filter)}: this core has ${DISTANCE_FILTERS.join(' and ')}`);
  }
  return s as PoseModelSidecar;
}
