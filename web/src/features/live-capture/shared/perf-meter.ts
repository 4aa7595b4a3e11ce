// Rolling figures for the debug panel and the browser bench: packet -> pose latency,
// worker time per frame, frame gaps. Plain numbers, no timers of its own.

/** The last `capacity` samples of one quantity, with quantiles. */
export class RollingSamples {
  readonly #values: Float64Array;
  #next = 0;
  #count = 0;

  constructor(capacity = 1200) {
    this.#values = new Float64Array(capacity);
  }

  add(v: number): void {
    if (!Number.isFinite(v)) return;
    this.#values[this.#next] = v;
    this.#next = (this.#next + 1) % this.#values.length;
    this.#count = Math.min(this.#count + 1, this.#values.length);
  }

  get count(): number {
    return this.#count;
  }

  /** Quantile `q` (0-1) of the samples held; NaN when there are none. */
  quantile(q: number): number {
    if (this.#count === 0) return Number.NaN;
    const sorted = Array.from(this.#values.subarray(0, this.#count)).sort((a, b) => a - b);
    return sorted[Math.min(sorted.length - 1, Math.floor(q * sorted.length))]!;
  }

  clear(): void {
    this.#next = 0;
    this.#count = 0;
  }
}

export interface PerfSnapshot {
  /** Arrival of a notification -> its step's frames (and poses) back on the page, ms. */
  latencyMedianMs: number;
  latencyP95Ms: number;
  /** The latency's parts (medians, ms): arrival -> the worker starting the step (the
   * session's post and the worker's queue), the step itself, and its end -> the page
   * taking the answer (the page's queue, behind its animation frames). */
  latencyPartsMs: { toWorker: number; inWorker: number; backToPage: number };
  /** Worker time per emitted frame: fusion core and pose model, ms (median). */
  coreMsPerFrame: number;
  modelMsPerFrame: number;
  /** Frames received, and model frames missing between consecutive ones (time gaps). */
  frames: number;
  droppedFrames: number;
}

export class PipelinePerf {
  readonly latencyMs = new RollingSamples();
  readonly toWorkerMs = new RollingSamples();
  readonly inWorkerMs = new RollingSamples();
  readonly backToPageMs = new RollingSamples();
  readonly coreMs = new RollingSamples(300);
  readonly modelMs = new RollingSamples(300);
  frames = 0;
  droppedFrames = 0;
  #lastFrameS = Number.NaN;

  /** One frame's time: counts the frames a gap of more than 1.5 periods skipped. */
  frameAt(timeS: number, periodS: number): void {
    this.frames += 1;
    const gap = timeS - this.#lastFrameS;
    if (gap > 1.5 * periodS) this.droppedFrames += Math.round(gap / periodS) - 1;
    this.#lastFrameS = timeS;
  }

  /** Forgets every figure (a bench starts measuring after its warm-up). */
  reset(): void {
    this.latencyMs.clear();
    this.toWorkerMs.clear();
    this.inWorkerMs.clear();
    this.backToPageMs.clear();
    this.coreMs.clear();
    this.modelMs.clear();
    this.frames = 0;
    this.droppedFrames = 0;
    this.#lastFrameS = Number.NaN;
  }

  /** A replay looped or the core restarted: frame times start again. */
  restart(): void {
    this.#lastFrameS = Number.NaN;
  }

  snapshot(): PerfSnapshot {
    return {
      latencyMedianMs: this.latencyMs.quantile(0.5),
      latencyP95Ms: this.latencyMs.quantile(0.95),
      latencyPartsMs: {
        toWorker: this.toWorkerMs.quantile(0.5),
        inWorker: this.inWorkerMs.quantile(0.5),
        backToPage: this.backToPageMs.quantile(0.5),
      },
      coreMsPerFrame: this.coreMs.quantile(0.5),
      modelMsPerFrame: this.modelMs.quantile(0.5),
      frames: this.frames,
      droppedFrames: this.droppedFrames,
    };
  }
}
