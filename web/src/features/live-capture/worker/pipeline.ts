// The pipeline worker's API: owns the wasm core (and, later, the onnxruntime-web
// session). Runs inside the worker (worker/pipeline.worker.ts); the page reaches it
// through PipelineBridge. No DOM.
import type { CalibrationResult, CalibrationStep } from '../../calibration/shared/steps';
import type { PipelineStats } from '../../status/shared/stats';
import { forEachInBatch, type NotificationBatch } from '../shared/batch';
import type { FrameLayout, OpenResult, PipelineConfig } from '../shared/pipeline-config';
import type { PackedRawRecords } from '../shared/raw-stream';
import { createCore, type CaptureCore, type CoreModule } from './core';
import { encodeRawStreamWith, parseRawStreamWith, type RawStreamModule } from './raw-stream-codec';

export interface StepResult {
  /** Frames that became ready, `layout.stride` floats each (buffer transferred). */
  frames: Float32Array;
  frameCount: number;
  /** Present when asked for. */
  stats?: PipelineStats;
}

export function createPipelineApi(loadModule: () => Promise<CoreModule & Partial<RawStreamModule>>) {
  let module: Promise<CoreModule & Partial<RawStreamModule>> | undefined;
  let session: { core: CaptureCore; layout: FrameLayout } | undefined;

  const loaded = () =>
    (module ??= loadModule().catch((e: unknown) => {
      module = undefined; // let a later call retry
      throw new Error(`pipeline: the wasm core failed to load: ${e instanceof Error ? e.message : String(e)}`);
    }));
  const rawStreamModule = async (): Promise<RawStreamModule> => {
    const mod = await loaded();
    if (!mod.parseRawStream || !mod.encodeRawStream) throw new Error('pipeline: this wasm build has no raw-stream codec');
    return mod as RawStreamModule;
  };

  const open = (): { core: CaptureCore; layout: FrameLayout } => {
    if (!session) throw new Error('pipeline: not open (call open first)');
    return session;
  };

  return {
    /** Starts (or restarts) a session: a fresh core with `config`. Loads wasm on first use. */
    async open(config: PipelineConfig): Promise<OpenResult> {
      const mod = await loaded();
      session?.core.free();
      session = undefined;
      const { core, layout, kind } = createCore(mod, JSON.stringify(config));
      session = { core, layout };
      return { layout, coreKind: kind, protocolVersion: mod.protocolVersion() };
    },

    /** Pushes a batch of notifications, then emits every frame due by `nowMs`. */
    step(batch: NotificationBatch, nowMs: number, wantStats: boolean): StepResult {
      const { core, layout } = open();
      if (core.pushMany) {
        if (batch.lengths.length > 0) core.pushMany(batch.bytes, batch.lengths, batch.timesMs);
      } else forEachInBatch(batch, (bytes, t) => core.push(bytes, t));
      const frameCount = core.poll(nowMs);
      const frames = frameCount > 0 ? core.takeFrames() : new Float32Array(0);
      const stats = wantStats ? (JSON.parse(core.statsJson(nowMs)) as PipelineStats) : undefined;
      return { frames, frameCount: frames.length / layout.stride, stats };
    },

    /** Runs one calibration step over [startMs, endMs] (session clock). A refusal is a
     * result with `ok: false` and a reason, not an error. */
    calibrate(step: CalibrationStep, startMs: number, endMs: number): CalibrationResult {
      return JSON.parse(open().core.calibrate(step, startMs, endMs)) as CalibrationResult;
    },

    /** Reads a raw stream file with the core's reader (independent of any session).
     * Throws `RawStreamError` (code `raw_stream`) naming what is wrong and where. */
    async parseRawStream(file: Uint8Array, allowTruncated: boolean): Promise<PackedRawRecords> {
      return parseRawStreamWith(await rawStreamModule(), file, allowTruncated);
    },

    /** Writes records as a raw stream file with the core's writer. */
    async encodeRawStream(records: PackedRawRecords): Promise<Uint8Array> {
      return encodeRawStreamWith(await rawStreamModule(), records);
    },

    close(): void {
      session?.core.free();
      session = undefined;
    },
  };
}

export type PipelineApi = ReturnType<typeof createPipelineApi>;
