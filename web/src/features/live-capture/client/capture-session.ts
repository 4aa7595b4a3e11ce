// One capture session: a Transport feeding the pipeline worker. Notifications are
// queued as they arrive and sent to the worker as soon as it is free, in one transferred
// batch (whatever came in while the previous step ran), and at least every `tickMs`; each
// step returns the frames due by then and, every `statsEveryMs`, the core's stats.
// Times crossing to the worker are ms since the session started, on the shared host
// clock, so frames carry small, exact float times.
import { Emitter } from '../../../commons/emitter';
import { hostNow } from '../../../shared/clock';
import type { CalibrationResult, CalibrationStep } from '../../calibration/shared/steps';
import type { PipelineStats } from '../../status/shared/stats';
import { packBatch, type NotificationBatch } from '../shared/batch';
import { defaultPipelineConfig, type FrameLayout, type OpenOptions, type OpenResult, type PipelineConfig } from '../shared/pipeline-config';
import { PipelinePerf } from '../shared/perf-meter';
import type { CalibrationWindow, LinkEvent, LinkState, Notification, Transport, TransportKind } from '../shared/transport';
import type { StepResult } from '../worker/pipeline';

/** What the session needs of the worker bridge (PipelineBridge; a fake in tests). */
export interface SessionBridge {
  open(signal: AbortSignal, config: PipelineConfig, options?: OpenOptions): Promise<OpenResult>;
  step(signal: AbortSignal, batch: NotificationBatch, nowMs: number, wantStats: boolean): Promise<StepResult>;
  calibrate(signal: AbortSignal, step: CalibrationStep, startMs: number, endMs: number): Promise<CalibrationResult>;
}

export interface SessionOptions {
  config?: PipelineConfig;
  /** How the worker opens each session (the pose model to run). */
  open?: OpenOptions;
  /** Period of worker steps, ms (frames reach the UI at most this late). */
  tickMs?: number;
  /** Period of stats snapshots, ms. */
  statsEveryMs?: number;
  clock?: () => number;
}

/** Latest state of one link, for the UI. */
export interface LinkStatus {
  link: string;
  node?: string;
  state: LinkState;
  attempt?: number;
  retryInMs?: number;
  /** Host time the state was entered, ms on the session clock. */
  sinceMs: number;
  /** Times the link came back after `reconnecting`. */
  reconnects: number;
  error?: string;
}

export interface FramesEvent {
  frames: Float32Array;
  count: number;
  layout: FrameLayout;
  /** The pose model's `pelvis_rest_m` when the frames carry a pose: the world pelvis is `root_pos_m` plus this. */
  pelvisRestM?: readonly number[];
}

/** A calibration step the session ran, with its answer (times on the session clock). */
export interface CalibrationEvent {
  step: CalibrationStep;
  startMs: number;
  endMs: number;
  result: CalibrationResult;
}

/** Steps the session posts ahead of the worker's answers (the worker runs them in order). */
const MAX_IN_FLIGHT = 4;

export class CaptureSession {
  readonly frames = new Emitter<FramesEvent>();
  /** Every notification as it arrives (what a recording stores), and `restarted` where a
   * looping replay went back to its start (the core is opened afresh there). */
  readonly received = new Emitter<Notification | 'restarted'>();
  readonly calibrated = new Emitter<CalibrationEvent>();
  readonly stats = new Emitter<PipelineStats>();
  readonly links = new Emitter<LinkStatus[]>();
  /** The session stopped because of this error (the worker failed, or connecting failed). */
  readonly failures = new Emitter<Error>();
  /** Calibration steps the stream itself asked for (the demo's T-pose), with their results. */
  readonly autoCalibrations = new Emitter<CalibrationResult>();
  /** Latency, worker time and frame gaps of this session. */
  readonly perf = new PipelinePerf();

  readonly #bridge: SessionBridge;
  #config: PipelineConfig;
  readonly #openOptions: OpenOptions;
  readonly #tickMs: number;
  readonly #statsEveryMs: number;
  readonly #clock: () => number;
  #abort = new AbortController();
  #transport: Transport | undefined;
  #unsubscribe: (() => void)[] = [];
  #pending: Notification[] = [];
  /** When each pending notification reached the session (host clock): where latency starts. */
  #pendingArrivals: number[] = [];
  /** Notifications from before a replay restarted: stepped through the old core first. */
  #beforeRestart: Notification[] | undefined;
  #timer: ReturnType<typeof setTimeout> | undefined;
  /** Steps posted to the worker and not answered yet. The worker runs them in order, so
   * new data goes at once rather than after the previous answer, which reaches the page
   * only between the avatar's animation frames (on software GL, most of a frame later). */
  #inFlight = 0;
  /** The core is being reopened after a replay restart: no step may go in between. */
  #reopening = false;
  /** The stream's calibration window, run once the session clock has passed its end. */
  #calibrationDue: CalibrationWindow | undefined;
  #originMs = 0;
  #lastStatsMs = -Infinity;
  #layout: FrameLayout | undefined;
  #linkStatus = new Map<string, LinkStatus>();
  #opened: OpenResult | undefined;

  constructor(bridge: SessionBridge, opts: SessionOptions = {}) {
    this.#bridge = bridge;
    this.#config = opts.config ?? defaultPipelineConfig;
    this.#openOptions = opts.open ?? {};
    this.#tickMs = opts.tickMs ?? 20;
    this.#statsEveryMs = opts.statsEveryMs ?? 250;
    this.#clock = opts.clock ?? hostNow;
  }

  /** The wearer's height, m: used from the next `start` (the core is built with it). */
  setBodyHeight(heightM: number): void {
    if (!(heightM > 1 && heightM < 2.5)) throw new RangeError(`body height ${heightM} m is not plausible`);
    this.#config = { ...this.#config, body_height_m: heightM };
  }

  /** Which transport runs, if any. */
  get kind(): TransportKind | undefined {
    return this.#transport?.kind;
  }

  get transport(): Transport | undefined {
    return this.#transport;
  }

  /** What the core is opened with. */
  get config(): PipelineConfig {
    return this.#config;
  }

  /** What the worker answered when the session opened. */
  get opened(): OpenResult | undefined {
    return this.#opened;
  }

  /** Session clock: ms since `start`. */
  nowMs(): number {
    return this.#clock() - this.#originMs;
  }

  /**
   * Opens the core and connects `transport`, both at once: a Web Bluetooth prompt must
   * open within the user gesture that called this, not after the wasm core has loaded.
   * Rejects (and stops) when either fails.
   */
  async start(transport: Transport): Promise<OpenResult> {
    await this.stop();
    this.#abort = new AbortController();
    const signal = this.#abort.signal;
    this.#transport = transport;
    this.#originMs = this.#clock();
    this.#lastStatsMs = -Infinity;
    this.#linkStatus.clear();
    this.#calibrationDue = undefined;
    this.#opened = undefined;
    this.#inFlight = 0;
    this.#reopening = false;
    this.perf.restart();
    this.#unsubscribe = [
      transport.onNotification((n) => {
        this.#pending.push(n);
        this.#pendingArrivals.push(this.#clock());
        this.received.emit(n);
        this.#kick();
      }),
      transport.onLink((e) => this.#onLink(e)),
    ];
    if (transport.onCalibrationWindow) this.#unsubscribe.push(transport.onCalibrationWindow((w) => (this.#calibrationDue = w)));
    try {
      const [opened] = await Promise.all([this.#bridge.open(signal, this.#config, this.#openOptions), transport.connect(signal)]);
      this.#opened = opened;
      this.#layout = opened.layout;
      this.#schedule();
      return opened;
    } catch (e) {
      await this.stop();
      throw e;
    }
  }

  /** Disconnects the transport and stops stepping. The worker stays for the next session,
   * unless a call was in flight: aborting that terminates it (the bridge starts another). */
  async stop(): Promise<void> {
    clearTimeout(this.#timer);
    this.#timer = undefined;
    this.#calibrationDue = undefined;
    this.#unsubscribe.forEach((u) => u());
    this.#unsubscribe = [];
    const t = this.#transport;
    this.#transport = undefined;
    this.#pending = [];
    this.#pendingArrivals = [];
    this.#beforeRestart = undefined;
    this.#abort.abort();
    if (t) {
      await t.disconnect().catch(() => undefined);
      // The transport's own `disconnected` events came after unsubscribing: mark the links here.
      for (const s of this.#linkStatus.values()) s.state = 'disconnected';
      this.links.emit([...this.#linkStatus.values()]);
    }
  }

  /** Runs a calibration step over [startMs, endMs] of the session clock. */
  calibrate(step: CalibrationStep, startMs: number, endMs: number): Promise<CalibrationResult> {
    if (!this.#transport) return Promise.reject(new Error('calibrate: no session'));
    return this.#bridge.calibrate(this.#abort.signal, step, startMs, endMs).then((result) => {
      this.calibrated.emit({ step, startMs, endMs, result });
      return result;
    });
  }

  #onLink(e: LinkEvent) {
    const prev = this.#linkStatus.get(e.link);
    if (e.state === 'restarted') {
      // A looping replay went back to its start: node clocks and sequence numbers jump
      // back, so the core starts afresh. What arrived before belongs to the old core.
      this.#beforeRestart = [...(this.#beforeRestart ?? []), ...this.#pending];
      this.#pending = [];
      this.#pendingArrivals = [];
      this.received.emit('restarted');
    }
    const came_back = prev?.state === 'reconnecting' && e.state === 'connected';
    this.#linkStatus.set(e.link, {
      link: e.link,
      node: e.node,
      state: e.state === 'restarted' ? 'connected' : e.state,
      attempt: e.attempt,
      retryInMs: e.retryInMs,
      sinceMs: this.nowMs(),
      reconnects: (prev?.reconnects ?? 0) + (came_back ? 1 : 0),
      error: e.error?.message,
    });
    this.links.emit([...this.#linkStatus.values()]);
  }

  #schedule() {
    clearTimeout(this.#timer);
    this.#timer = setTimeout(() => void this.#tick(), this.#tickMs);
  }

  /** New data: step now, in this task, up to `MAX_IN_FLIGHT` steps ahead of the answers.
   * Every hop through the page's task queue waits behind the avatar's animation frames,
   * so the batch goes to the worker without one. */
  #kick() {
    if (this.#inFlight >= MAX_IN_FLIGHT || this.#reopening || !this.#opened || this.#abort.signal.aborted) return;
    clearTimeout(this.#timer);
    void this.#tick();
  }

  async #tick(): Promise<void> {
    const signal = this.#abort.signal;
    if (signal.aborted || this.#reopening) return;
    try {
      if (this.#beforeRestart) {
        if (this.#inFlight > 0) return; // the last answer to come back steps again
        this.#reopening = true;
        const old = this.#beforeRestart;
        this.#beforeRestart = undefined;
        this.#emitFrames(await this.#bridge.step(signal, packBatch(old, this.#originMs), this.nowMs(), false));
        this.#layout = (await this.#bridge.open(signal, this.#config, this.#openOptions)).layout;
        this.perf.restart();
        this.#reopening = false;
      }
      const arrivals = this.#pendingArrivals;
      this.#pendingArrivals = [];
      const sent = this.#pending;
      const batch = packBatch(sent, this.#originMs);
      this.#pending = [];
      const now = this.nowMs();
      const wantStats = now - this.#lastStatsMs >= this.#statsEveryMs;
      if (wantStats) this.#lastStatsMs = now;
      this.#inFlight++;
      let result: StepResult;
      try {
        result = await this.#bridge.step(signal, batch, now, wantStats);
      } finally {
        this.#inFlight--;
      }
      if (signal.aborted) return;
      // Latency counts steps that gave poses (or frames, when no model runs): before the
      // T-pose the model is idle and the step is the fusion core's alone.
      const { coreMs, modelMs, posedFrames } = result.timing;
      if (result.frameCount > 0 && (posedFrames > 0 || !this.#opened?.poseModel)) {
        const done = this.#clock();
        const { startMs, endMs } = result.timing;
        for (const t of arrivals) {
          this.perf.latencyMs.add(done - t);
          this.perf.toWorkerMs.add(startMs - t);
        }
        this.perf.inWorkerMs.add(endMs - startMs);
        this.perf.backToPageMs.add(done - endMs);
        this.perf.coreMs.add(coreMs / result.frameCount);
        if (posedFrames > 0) this.perf.modelMs.add(modelMs / posedFrames);
      }
      this.#emitFrames(result);
      if (result.stats) this.stats.emit(result.stats);
      await this.#runDueCalibration(signal);
      if (signal.aborted) return;
      if (this.#pending.length > 0 || this.#beforeRestart) this.#kick();
      else if (this.#inFlight === 0) this.#schedule();
    } catch (e) {
      this.#reopening = false;
      if (signal.aborted) return;
      const err = e instanceof Error ? e : new Error(String(e));
      await this.stop();
      this.failures.emit(err);
    }
  }

  /** Runs the stream's calibration steps once its window is in the core. */
  async #runDueCalibration(signal: AbortSignal): Promise<void> {
    const w = this.#calibrationDue;
    if (!w || this.#clock() < w.endMs + this.#tickMs) return;
    this.#calibrationDue = undefined;
    for (const step of w.steps) {
      const startMs = w.startMs - this.#originMs;
      const endMs = w.endMs - this.#originMs;
      const result = await this.#bridge.calibrate(signal, step, startMs, endMs);
      if (signal.aborted) return;
      this.calibrated.emit({ step, startMs, endMs, result });
      this.autoCalibrations.emit(result);
    }
  }

  #emitFrames(r: StepResult) {
    const layout = this.#layout;
    if (r.frameCount === 0 || !layout) return;
    const t = typeof layout.time_s === 'number' ? layout.time_s : layout.time_s[0];
    const period = 1 / this.#config.model_rate_hz;
    for (let k = 0; k < r.frameCount; k++) this.perf.frameAt(r.frames[k * layout.stride + t]!, period);
    this.frames.emit({ frames: r.frames, count: r.frameCount, layout, pelvisRestM: this.#opened?.poseModel?.pelvis_rest_m });
  }
}
