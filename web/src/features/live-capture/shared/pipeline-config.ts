// What the pipeline worker is opened with, and what it answers.

/** `new Pipeline(configJson)`. */
export interface PipelineConfig {
  /** Frames per second the core emits (the model's rate). */
  model_rate_hz: number;
  /** Wearer's height, m (scales the body model and plausible-distance bounds). */
  body_height_m: number;
}

export const defaultPipelineConfig: PipelineConfig = { model_rate_hz: 60, body_height_m: 1.75 };

/**
 * `frameLayout()`: where each quantity sits in a frame of `stride` floats, as
 * [offset, length] (`time_s` may also be a bare offset). Which quantities exist depends
 * on the core: read them by name and treat a missing one as absent.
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

/** Offset of the frame time (s, session clock). */
export function timeOffset(layout: FrameLayout): number {
  return typeof layout.time_s === 'number' ? layout.time_s : layout.time_s[0];
}

/** Which core the worker runs: the Rust pipeline, or the decode-only stand-in. */
export type CoreKind = 'pipeline' | 'interim';

/** How the worker opens a session, beside the core's own config. */
export interface OpenOptions {
  /** Base URL of the pose model (`<url>.onnx` + `<url>.json`, e.g. `models/uip`); none: no poses. */
  poseModelUrl?: string;
}

export interface OpenResult {
  layout: FrameLayout;
  coreKind: CoreKind;
  protocolVersion: number;
  /** The pose model that runs, when one does. */
  poseModel?: { name: string; params: number; licence: string };
  /** Why no pose model runs although one was asked for. */
  poseModelError?: string;
}
