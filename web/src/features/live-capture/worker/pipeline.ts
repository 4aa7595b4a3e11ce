// The pipeline worker's API: owns the wasm core and the pose model (onnxruntime-web).
// Runs inside the worker (worker/pipeline.worker.ts); the page reaches it through
// PipelineBridge, and the avatar's render loop takes the poses from it directly through
// a MessagePort (`attachAvatar`). No DOM.
import { FRAME, LAYOUT_JSON, MODEL_INPUT } from '../../../generated/layout';
import type { CalibrationResult, CalibrationStep } from '../../calibration/shared/steps';
import { withPoseFields } from '../../pose/shared/pose-layout';
import type { PoseModel } from '../../pose/worker/pose-model';
import type { PipelineStats } from '../../status/shared/stats';
import { packPoses } from '../../viewer/shared/avatar-messages';
import type { NotificationBatch } from '../shared/batch';
import { CORE_FRAME_LAYOUT, type FrameLayout, type OpenOptions, type OpenResult, type PipelineConfig } from '../shared/pipeline-config';
import type { PackedRawRecords } from '../shared/raw-stream';
import { encodeRawStreamWith, parseRawStreamWith, type RawStreamModule } from './raw-stream-codec';

/** The wasm `Pipeline` (web/src/wasm/pkg/uip_wasm.js), as the worker uses it. */
export interface CaptureCore {
  pushMany(bytes: Uint8Array, lengths: Uint32Array, hostTimesMs: Float64Array): void;
  poll(hostTimeMs: number): number;
  takeFrames(): Float32Array;
  /** Node and pair health as of `hostTimeMs` (ages and rates need a "now"). */
  statsJson(hostTimeMs: number): string;
  calibrate(step: string, startMs: number, endMs: number): string;
  free(): void;
}

/** What the worker needs of the wasm module. */
export interface CoreModule extends RawStreamModule {
  Pipeline: new (configJson: string) => CaptureCore;
  layoutJson(): string;
  protocolVersion(): number;
}

export interface StepResult {
  /** Frames that became ready, `layout.stride` floats each (buffer transferred). */
  frames: Float32Array;
  frameCount: number;
  /** Present when asked for. */
  stats?: PipelineStats;
  /** Worker time spent in this step, ms: the fusion core and the pose model, and the
   * frames the model posed; when the step began and ended on the shared host clock
   * (`hostNow`), which splits the latency into the trip there, the work, the trip back. */
  timing: { coreMs: number; modelMs: number; posedFrames: number; startMs: number; endMs: number };
}

/** Loads the pose model at a base URL (`<url>.onnx` + `<url>.json`). */
export type PoseModelLoader = (baseUrl: string) => Promise<PoseModel>;

interface Session {
  core: CaptureCore;
  /** What the page gets: the core's frame (`FRAME`), plus the pose fields (`POSE`) when a model runs. */
  layout: FrameLayout;
  pose: PoseModel | undefined;
  /** A T-pose calibration was applied: before it the segment orientations the model
   * reads are the sensors' own, and its output would be noise. */
  posed: boolean;
}

/** The model input's acceleration and orientation slots, in a core frame: a frame needs
 * them all (the distances may be NaN, not measured). */
const IMU_INPUT = [MODEL_INPUT.fields.acc_root_frame_mps2, MODEL_INPUT.fields.ori_root_frame_rowmajor3x3].map(
  (f) => [FRAME.fields.model_input.offset + f.offset, f.len] as const,
);

export function createPipelineApi(loadModule: () => Promise<CoreModule>, loadPoseModel?: PoseModelLoader) {
  let module: Promise<CoreModule> | undefined;
  let session: Session | undefined;
  const models = new Map<string, Promise<PoseModel>>();
  /** Where the avatar's render loop listens for poses, once the page has attached it. */
  let avatar: MessagePort | undefined;

  const loaded = () =>
    (module ??= loadModule().then(
      (mod) => {
        // The TypeScript layout is generated from the core at build time; a wasm build
        // from another core would put every field in the wrong place.
        if (mod.layoutJson() !== LAYOUT_JSON) {
          throw new Error('the frame layout of this wasm build differs from the one the app was built with (web/src/generated/layout.ts): rebuild with `bash scripts/build.sh`');
        }
        return mod;
      },
    ).catch((e: unknown) => {
      module = undefined; // let a later call retry
      throw new Error(`pipeline: the wasm core failed to load: ${e instanceof Error ? e.message : String(e)}`);
    }));

  const open = (): Session => {
    if (!session) throw new Error('pipeline: not open (call open first)');
    return session;
  };

  const poseModel = (url: string): Promise<PoseModel> => {
    if (!loadPoseModel) return Promise.reject(new Error('this worker has no pose model runtime'));
    let p = models.get(url);
    if (!p) {
      p = loadPoseModel(url);
      models.set(url, p);
      p.catch(() => models.delete(url)); // a later open retries
    }
    return p;
  };

  /** Runs the model over the core's frames; returns frames in the page's layout. */
  const runPose = async (s: Session, core: Float32Array, count: number): Promise<{ frames: Float32Array; posed: number }> => {
    const pose = s.pose!;
    const inStride = FRAME.stride;
    const outStride = s.layout.stride;
    const out = new Float32Array(count * outStride);
    const inputAt = FRAME.fields.model_input.offset;
    const inputLen = MODEL_INPUT.stride;
    const inputs = new Float32Array(count * inputLen);
    let posed = 0;
    let run = 0; // frames gathered for the next model call (consecutive posable frames)
    let runStart = 0;
    const flush = async () => {
      await pose.run(inputs, run, out, runStart * outStride + inStride, outStride);
      posed += run;
      run = 0;
    };
    for (let k = 0; k < count; k++) {
      const frame = core.subarray(k * inStride, (k + 1) * inStride);
      out.set(frame, k * outStride);
      const input = frame.subarray(inputAt, inputAt + inputLen);
      // Before the T-pose there is nothing to pose; a frame with a stale node has no
      // orientation to give (the model would carry NaN in its state for good). Such
      // frames get no pose (NaN: the avatar holds its last one) and split the calls.
      if (!s.posed || !IMU_INPUT.every(([at, len]) => frame.subarray(at, at + len).every(Number.isFinite))) {
        if (run > 0) await flush();
        out.fill(Number.NaN, k * outStride + inStride, (k + 1) * outStride);
        continue;
      }
      if (run === 0) runStart = k;
      inputs.set(input, run * inputLen);
      run += 1;
    }
    if (run > 0) await flush();
    return { frames: out, posed };
  };

  return {
    /** Starts (or restarts) a session: a fresh core with `config`, and the pose model of
     * `options.poseModelUrl` with zero state. Loads wasm (and the model) on first use. A
     * model that fails to load leaves the session running without poses, and says why. */
    async open(config: PipelineConfig, options: OpenOptions = {}): Promise<OpenResult> {
      const mod = await loaded();
      session?.core.free();
      session = undefined;
      let pose: PoseModel | undefined;
      let poseError: string | undefined;
      if (options.poseModelUrl) {
        try {
          pose = await poseModel(options.poseModelUrl);
          pose.reset();
        } catch (e) {
          poseError = e instanceof Error ? e.message : String(e);
        }
      }
      // The ranges are fused the way the model's training data fused them.
      const distanceFilter = pose?.sidecar.distance_filter ?? config.distance_filter ?? 'pairs';
      const core = new mod.Pipeline(JSON.stringify({ ...config, distance_filter: distanceFilter }));
      session = { core, layout: pose ? withPoseFields(CORE_FRAME_LAYOUT) : CORE_FRAME_LAYOUT, pose, posed: false };
      const s = pose?.sidecar;
      return {
        layout: session.layout,
        distanceFilter,
        coreKind: 'pipeline',
        protocolVersion: mod.protocolVersion(),
        poseModel: s ? { name: s.model, params: s.params, licence: s.licence, pelvis_rest_m: s.pelvis_rest_m } : undefined,
        poseModelError: poseError,
      };
    },

    /** Pushes a batch of notifications, then emits every frame due by `nowMs` (with its
     * pose when a model runs); the posed frames' poses also go to the avatar's port. */
    async step(batch: NotificationBatch, nowMs: number, wantStats: boolean): Promise<StepResult> {
      const s = open();
      const t0 = performance.now();
      const { core } = s;
      if (batch.lengths.length > 0) core.pushMany(batch.bytes, batch.lengths, batch.timesMs);
      const ready = core.poll(nowMs);
      let frames = ready > 0 ? core.takeFrames() : new Float32Array(0);
      const count = frames.length / FRAME.stride;
      const t1 = performance.now();
      let posedFrames = 0;
      if (s.pose && count > 0) ({ frames, posed: posedFrames } = await runPose(s, frames, count));
      if (avatar && posedFrames > 0) {
        const poses = packPoses(s.layout, frames, count, s.pose!.sidecar.pelvis_rest_m);
        if (poses) avatar.postMessage(poses, [poses.poses.buffer, poses.timesS.buffer]);
      }
      const t2 = performance.now();
      const stats = wantStats ? (JSON.parse(core.statsJson(nowMs)) as PipelineStats) : undefined;
      const { timeOrigin } = performance;
      const timing = { coreMs: t1 - t0, modelMs: t2 - t1, posedFrames, startMs: timeOrigin + t0, endMs: timeOrigin + t2 };
      return { frames, frameCount: count, stats, timing };
    },

    /** Runs one calibration step over [startMs, endMs] (session clock). A refusal is a
     * result with `ok: false` and a reason, not an error. An applied T-pose starts the
     * pose model afresh (zero state, the body at the origin): a new calibration is a new
     * start, as every training clip began after its own. */
    calibrate(step: CalibrationStep, startMs: number, endMs: number): CalibrationResult {
      const s = open();
      const r = JSON.parse(s.core.calibrate(step, startMs, endMs)) as CalibrationResult;
      if (r.ok && step === 'tpose') {
        s.posed = true;
        s.pose?.reset();
      }
      return r;
    },

    /** Posts every step's poses to `port` from now on (the avatar's render loop holds
     * the other end); replaces the previous port. */
    attachAvatar(port: MessagePort): void {
      avatar?.close();
      avatar = port;
    },

    /** Reads a raw stream file with the core's reader (independent of any session).
     * Throws `RawStreamError` (code `raw_stream`) naming what is wrong and where. */
    async parseRawStream(file: Uint8Array, allowTruncated: boolean, maxRecords?: number): Promise<PackedRawRecords> {
      return parseRawStreamWith(await loaded(), file, allowTruncated, maxRecords);
    },

    /** Writes records as a raw stream file with the core's writer. */
    async encodeRawStream(records: PackedRawRecords): Promise<Uint8Array> {
      return encodeRawStreamWith(await loaded(), records);
    },

    close(): void {
      session?.core.free();
      session = undefined;
    },
  };
}

export type PipelineApi = ReturnType<typeof createPipelineApi>;
