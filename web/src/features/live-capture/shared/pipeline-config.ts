// What the pipeline worker is opened with, and what it answers.
import { FRAME, PAIRS, SENSORS } from '../../../generated/layout';

/** `new Pipeline(configJson)`. */
export interface PipelineConfig {
  /** Frames per second the core emits (the model's rate). */
  model_rate_hz: number;
  /** Wearer's height, m (scales the body model and plausible-distance bounds). */
  body_height_m: number;
  /** Which filter fuses the ranges: one EKF per pair, or one over the whole body. The
   * worker sets the one the pose model was trained with (its sidecar's); 'pairs' without. */
  distance_filter?: DistanceFilter;
}

/** The core's distance filters (`uip_fusion::pair_ekf`, `uip_fusion::body_ekf`). */
export type DistanceFilter = 'pairs' | 'body';
export const DISTANCE_FILTERS: readonly DistanceFilter[] = ['pairs', 'body'];

export const defaultPipelineConfig: PipelineConfig = { model_rate_hz: 60, body_height_m: 1.75 };

/**
 * Where each quantity sits in a frame of `stride` floats, as [offset, length] (`time_s`
 * may also be a bare offset): the core's frame (`FRAME`, generated from the core's
 * `layoutJson()`) and, when a pose model runs, the pose appended (`withPoseFields`). A
 * recording's manifest stores the layout of its frames in this form; which quantities
 * exist depends on what made them: read them by name and treat a missing one as absent.
 */
export interface FrameLayout {
  stride: number;
  time_s: number | [number, number];
  [quantity: string]: unknown;
}

/** [offset, length] of `name`, or undefined when this core's frames do not carry it. */
export function layoutRange(layout: FrameLayout, name: string): [number, number] | undefined {
  const r = layout[name];
  return Array.isArray(r) && typeof r[0] === 'number' && typeof r[1] === 'number' ? [r[0], r[1]] : undefined;
}

/** A generated layout table as FrameLayout entries, its offsets moved by `at`. */
export function layoutEntries(table: { fields: Record<string, { offset: number; len: number }> }, at = 0): Record<string, [number, number]> {
  return Object.fromEntries(Object.entries(table.fields).map(([name, f]) => [name, [at + f.offset, f.len]]));
}

/** The core's frames (`Pipeline.takeFrames()`). */
export const CORE_FRAME_LAYOUT: FrameLayout = {
  ...layoutEntries(FRAME),
  stride: FRAME.stride,
  time_s: [FRAME.fields.time_s.offset, FRAME.fields.time_s.len],
  // The order of the per-sensor and per-pair fields (exports label columns with them).
  sensors: [...SENSORS],
  pairs: PAIRS.map((p) => [...p]),
};

/** Offset of the frame time (s, session clock). */
export function timeOffset(layout: FrameLayout): number {
  return typeof layout.time_s === 'number' ? layout.time_s : layout.time_s[0];
}

/** Which core the worker runs: the Rust pipeline (the wasm build), the only one. */
export type CoreKind = 'pipeline';

/** How the worker opens a session, beside the core's own config. */
export interface OpenOptions {
  /** Base URL of the pose model (`<url>.onnx` + `<url>.json`, e.g. `models/uip`); none: no poses. */
  poseModelUrl?: string;
}

export interface OpenResult {
  layout: FrameLayout;
  /** The filter the core fuses the ranges with. */
  distanceFilter: DistanceFilter;
  coreKind: CoreKind;
  protocolVersion: number;
  /** The pose model that runs, when one does. */
  poseModel?: PoseModelInfo;
  /** Why no pose model runs although one was asked for. */
  poseModelError?: string;
}

/** The pose model a session runs, as the page sees it. */
export interface PoseModelInfo {
  name: string;
  params: number;
  licence: string;
  /** Pelvis rest position on the model's canonical body, m: the world pelvis is the
   * frame's `root_pos_m` (the model's output, 0 at its start) plus this. */
  pelvis_rest_m: [number, number, number];
}
