// Re-processing: a recording's raw packets, with their host times, fed through a fresh
// pipeline core (open/step, as fast as the core goes), calibrations run again where they
// ran, and the core opened afresh at each restart of a looping source. The result sits
// beside the recorded frames for comparison.
import type { NotificationBatch } from '../../live-capture/shared/batch';
import type { FrameLayout, OpenOptions, OpenResult, PipelineConfig } from '../../live-capture/shared/pipeline-config';
import type { CalibrationResult, CalibrationStep } from '../../calibration/shared/steps';
import type { StepResult } from '../../live-capture/worker/pipeline';
import { layoutRange, timeOffset } from '../../live-capture/shared/pipeline-config';
import { checkSessionManifest, RECORDING_LIMITS, RecordingFileError } from '../shared/recording-file';
import type { LoadedRecording } from './library';

export interface ReprocessBridge {
  open(signal: AbortSignal, config: PipelineConfig, options?: OpenOptions): Promise<OpenResult>;
  step(signal: AbortSignal, batch: NotificationBatch, nowMs: number, wantStats: boolean): Promise<StepResult>;
  calibrate(signal: AbortSignal, step: CalibrationStep, startMs: number, endMs: number): Promise<CalibrationResult>;
}

export interface ReprocessResult {
  layout: FrameLayout;
  frames: Float32Array;
  frameCount: number;
  /** Wall time it took, ms. */
  elapsedMs: number;
  /** Recording length over wall time. */
  speedX: number;
  coreKind: string;
  /** The pose model's pelvis rest (the world pelvis is `root_pos_m` plus this); zero without a model. */
  pelvisRestM: readonly number[];
  /** Gaps over `RECORDING_LIMITS.gapS` after which the core was opened afresh. */
  gapsClamped: number;
}

/** Notifications per step: big enough that the worker crossing costs nothing. */
const BATCH = 4000;

/** Yields to the event loop (a macrotask: input and rendering get their turn). */
const yieldToPage = () => new Promise<void>((resolve) => setTimeout(resolve, 0));

/** Re-processes `rec`. Everything taken from the recording is checked first
 * (`checkSessionManifest`: a bad calibration, restart or config field is a
 * `RecordingFileError`, never a hang); the loop yields to the page after every step and
 * stops with an AbortError when `signal` aborts. A stretch of more than
 * `RECORDING_LIMITS.gapS` without notifications opens the core afresh after it (as a
 * restart does) rather than making frames for all of it; the frames made are held to
 * what the recording's length allows. */
export async function reprocess(
  rec: LoadedRecording,
  bridge: ReprocessBridge,
  opts: { signal?: AbortSignal; config?: PipelineConfig; open?: OpenOptions; onProgress?: (fraction: number) => void } = {},
): Promise<ReprocessResult> {
  const signal = opts.signal ?? new AbortController().signal;
  checkSessionManifest(rec.manifest);
  const config = opts.config ?? (rec.manifest.pipeline_config as unknown as PipelineConfig);
  const { raw } = rec;
  const n = raw.lengths.length;
  if (raw.timesUs.length !== n || raw.links.length !== n) throw new RecordingFileError('the raw records disagree in length', 'raw.uipraw');
  const offsets = new Uint32Array(n + 1);
  for (let i = 0; i < n; i++) offsets[i + 1] = offsets[i]! + raw.lengths[i]!;
  if (offsets[n] !== raw.bytes.length) throw new RecordingFileError('the raw records\' lengths disagree with their bytes', 'raw.uipraw');
  for (let i = 0; i < n; i++) {
    const t = raw.timesUs[i]!;
    if (!(Number.isFinite(t) && t >= 0 && (i === 0 || t >= raw.timesUs[i - 1]!))) throw new RecordingFileError(`notification ${i} has time ${t} µs (times must be finite and never go back)`, 'raw.uipraw');
  }
  const gapUs = RECORDING_LIMITS.gapS * 1e6;
  const durationS = n ? raw.timesUs[n - 1]! / 1e6 : 0;
  const rate = config.model_rate_hz ?? 60;
  // A frame per period over the notifications' span, plus a second's worth per (re)open
  // (the core's clock starts with its first packet).
  let maxFrames = Math.ceil((durationS + 1) * rate) + Math.ceil(rate);
  const t0 = performance.now();
  signal.throwIfAborted();
  let opened = await bridge.open(signal, config, opts.open);
  const out: Float32Array[] = [];
  let total = 0;
  let gapsClamped = 0;
  const keep = (r: StepResult) => {
    if (r.frameCount === 0) return;
    out.push(r.frames);
    total += r.frames.length;
    if (total / opened.layout.stride > maxFrames) {
      throw new RecordingFileError(`re-processing made more than ${maxFrames} frames for ${durationS.toFixed(1)} s at ${rate} Hz`, 'frames');
    }
  };
  const restarts = [...rec.manifest.restarts_us].sort((a, b) => a - b);
  const calibrations = [...rec.manifest.calibration].sort((a, b) => a.end_ms - b.end_ms);
  let i = 0;
  while (i < n) {
    signal.throwIfAborted();
    const before = { i, restarts: restarts.length, calibrations: calibrations.length };
    // Stop a batch at the next restart, the end of the next calibration window, or the
    // first gap over the limit.
    let end = Math.min(n, i + BATCH);
    for (let k = i + 1; k < end; k++) {
      if (raw.timesUs[k]! - raw.timesUs[k - 1]! > gapUs) {
        end = k;
        break;
      }
    }
    const nextRestart = restarts[0];
    const nextCal = calibrations[0];
    const limitUs = Math.min(nextRestart ?? Infinity, nextCal ? nextCal.end_ms * 1000 : Infinity);
    if (limitUs !== Infinity) {
      let k = i;
      while (k < end && raw.timesUs[k]! <= limitUs) k++;
      end = k;
    }
    if (end > i) {
      const timesMs = Float64Array.from(raw.timesUs.subarray(i, end), (t) => t / 1000);
      const batch: NotificationBatch = {
        bytes: raw.bytes.slice(offsets[i]!, offsets[end]!),
        lengths: raw.lengths.slice(i, end),
        timesMs,
      };
      keep(await bridge.step(signal, batch, timesMs[timesMs.length - 1]!, false));
      opts.onProgress?.(end / n);
      await yieldToPage();
    }
    i = end;
    const atUs = i < n ? raw.timesUs[i]! : Infinity;
    if (nextRestart !== undefined && atUs > nextRestart) {
      restarts.shift();
      opened = await bridge.open(signal, config, opts.open);
      maxFrames += Math.ceil(rate);
    } else if (nextCal && atUs > nextCal.end_ms * 1000) {
      calibrations.shift();
      await bridge.calibrate(signal, nextCal.step as CalibrationStep, nextCal.start_ms, nextCal.end_ms);
    } else if (end === i && i < n && limitUs !== Infinity && raw.timesUs[i]! > limitUs) {
      // Nothing before the limit (it fell between records): drop it and go on.
      if (nextRestart !== undefined && nextRestart === limitUs) restarts.shift();
      else calibrations.shift();
    } else if (i > 0 && i < n && raw.timesUs[i]! - raw.timesUs[i - 1]! > gapUs) {
      // Past a long gap: a fresh core, as at a restart, so the gap makes no frames.
      gapsClamped++;
      opened = await bridge.open(signal, config, opts.open);
      maxFrames += Math.ceil(rate);
    }
    // Every turn moves on (a record, a restart or a calibration): the loop always ends.
    if (i === before.i && restarts.length === before.restarts && calibrations.length === before.calibrations) {
      throw new RecordingFileError(`re-processing could not move past notification ${i}`, 'raw.uipraw');
    }
  }
  signal.throwIfAborted();
  const frames = new Float32Array(total);
  let o = 0;
  for (const f of out) (frames.set(f, o), (o += f.length));
  const elapsedMs = performance.now() - t0;
  const durationMs = n ? raw.timesUs[n - 1]! / 1000 : 0;
  return {
    layout: opened.layout,
    frames,
    frameCount: total / opened.layout.stride,
    elapsedMs,
    speedX: durationMs / Math.max(elapsedMs, 1e-3),
    coreKind: opened.coreKind,
    pelvisRestM: opened.poseModel?.pelvis_rest_m ?? [0, 0, 0],
    gapsClamped,
  };
}

/** Median interval between consecutive times (ms), `fallback` with fewer than two. */
function medianStep(times: Float64Array, fallback: number): number {
  if (times.length < 2) return fallback;
  const steps = Float64Array.from({ length: times.length - 1 }, (_, i) => times[i + 1]! - times[i]!).sort();
  return steps[steps.length >> 1]!;
}

/** Per quantity both layouts carry: how far the re-processed frames are from the
 * recorded ones (frames paired by time on the recording clock). */
export interface QuantityDiff {
  name: string;
  /** Mean of the recorded values and of the re-processed ones (finite values only). */
  meanA: number;
  meanB: number;
  rms: number;
  maxAbs: number;
  pairs: number;
}

export function compareFrames(
  a: { layout: FrameLayout; frames: Float32Array; offsetMs: number },
  b: { layout: FrameLayout; frames: Float32Array; offsetMs: number },
): QuantityDiff[] {
  const timesOf = (x: typeof a) => {
    const n = Math.floor(x.frames.length / x.layout.stride);
    const o = timeOffset(x.layout);
    return Float64Array.from({ length: n }, (_, i) => x.frames[i * x.layout.stride + o]! * 1000 - x.offsetMs);
  };
  const ta = timesOf(a);
  const tb = timesOf(b);
  // Pair each frame of a with the frame of b nearest in time (both sorted), within half a
  // frame period. The two frame clocks need not be in phase: each core starts its clock at
  // the first moment every node has data, and the live core had data before the recording
  // began, so a fixed window narrower than half a period can miss every frame.
  const halfPeriodMs = 0.5 * medianStep(tb.length > 1 ? tb : ta, 1000 / 60) + 1e-3;
  const pairs: [number, number][] = [];
  let j = 0;
  for (let i = 0; i < ta.length; i++) {
    while (j + 1 < tb.length && Math.abs(tb[j + 1]! - ta[i]!) <= Math.abs(tb[j]! - ta[i]!)) j++;
    if (tb.length && Math.abs(tb[j]! - ta[i]!) <= halfPeriodMs) pairs.push([i, j]);
  }
  const names = Object.keys(a.layout).filter((k) => k !== 'time_s' && layoutRange(a.layout, k) && layoutRange(b.layout, k)?.[1] === layoutRange(a.layout, k)![1]);
  return names.map((name) => {
    const [oa, len] = layoutRange(a.layout, name)!;
    const [ob] = layoutRange(b.layout, name)!;
    let sum = 0;
    let count = 0;
    let maxAbs = 0;
    let sumA = 0;
    let sumB = 0;
    for (const [i, k] of pairs) {
      for (let c = 0; c < len; c++) {
        const va = a.frames[i * a.layout.stride + oa + c]!;
        const vb = b.frames[k * b.layout.stride + ob + c]!;
        // NaN (not measured) and infinities (no estimate yet) are not differences.
        if (!Number.isFinite(va) || !Number.isFinite(vb)) continue;
        const d = va - vb;
        sum += d * d;
        sumA += va;
        sumB += vb;
        count++;
        maxAbs = Math.max(maxAbs, Math.abs(d));
      }
    }
    return { name, meanA: sumA / count, meanB: sumB / count, rms: count ? Math.sqrt(sum / count) : NaN, maxAbs, pairs: pairs.length };
  });
}
