// The page's one handle on the pipeline worker (squoosh's WorkerBridge pattern):
// - the worker starts lazily, on the first call;
// - every call takes an AbortSignal first; aborting terminates the worker (whatever it
//   was doing is lost) and the call rejects with an AbortError;
// - calls are posted at once and the worker runs them one at a time, in order (its
//   `expose` chains them); the page does not wait for one answer before sending the
//   next, because an answer reaches the page only between its animation frames;
// - a worker-side error is thrown here again (same name, message and `code`);
// - frames and notification batches move as transferable ArrayBuffers;
// - the avatar's render loop gets its own channel to each worker (`connectAvatar`): live
//   poses go there directly, not through the page.
// Unlike squoosh, there is no idle timeout: the worker holds the live session's state,
// so it lives until `terminate()`.
import type { CalibrationResult, CalibrationStep } from '../../features/calibration/shared/steps';
import type { NotificationBatch } from '../../features/live-capture/shared/batch';
import type { PackedRawRecords } from '../../features/live-capture/shared/raw-stream';
import type { OpenOptions, OpenResult, PipelineConfig } from '../../features/live-capture/shared/pipeline-config';
import type { PipelineApi, StepResult } from '../../features/live-capture/worker/pipeline';
import { transferablesOf, type RpcRequest, type RpcResponse } from '../../shared/rpc-messages';

type Method = keyof PipelineApi;
type Args<M extends Method> = Parameters<PipelineApi[M]>;
type Result<M extends Method> = Awaited<ReturnType<PipelineApi[M]>>;

function abortError(signal: AbortSignal): unknown {
  return signal.reason ?? new DOMException('The operation was aborted.', 'AbortError');
}

export class PipelineBridge {
  #createWorker: () => Worker;
  #worker: Worker | undefined;
  #nextId = 1;
  #pending = new Map<number, { resolve(v: unknown): void; reject(e: unknown): void }>();
  #avatar: ((port: MessagePort) => void) | undefined;

  /** `createWorker`: for tests; the default starts worker/pipeline.worker.ts. */
  constructor(createWorker?: () => Worker) {
    this.#createWorker =
      createWorker ??
      (() => new Worker(new URL('../../worker/pipeline.worker.ts', import.meta.url), { type: 'module', name: 'pipeline' }));
  }

  /** Opens a session (a fresh core, and the pose model's zero state); loads the wasm core
   * and the model on first use. */
  open(signal: AbortSignal, config: PipelineConfig, options: OpenOptions = {}): Promise<OpenResult> {
    return this.#call(signal, 'open', [config, options]);
  }

  /** Pushes a batch (its buffers are transferred: do not reuse them) and returns the frames due by `nowMs`. */
  step(signal: AbortSignal, batch: NotificationBatch, nowMs: number, wantStats: boolean): Promise<StepResult> {
    return this.#call(signal, 'step', [batch, nowMs, wantStats], transferablesOf(batch));
  }

  calibrate(signal: AbortSignal, step: CalibrationStep, startMs: number, endMs: number): Promise<CalibrationResult> {
    return this.#call(signal, 'calibrate', [step, startMs, endMs]);
  }

  /** Reads a raw stream file with the wasm core (the file's buffer is copied, not moved).
   * Rejects with a `RawStreamError` naming what is wrong and where, or when it holds
   * more than `maxRecords` notifications. */
  parseRawStream(signal: AbortSignal, file: Uint8Array, allowTruncated = false, maxRecords?: number): Promise<PackedRawRecords> {
    return this.#call(signal, 'parseRawStream', [file, allowTruncated, maxRecords]);
  }

  /** Writes records as a raw stream file with the wasm core (their buffers are transferred). */
  encodeRawStream(signal: AbortSignal, records: PackedRawRecords): Promise<Uint8Array> {
    return this.#call(signal, 'encodeRawStream', [records], transferablesOf(records));
  }

  /** Gives `attach` a MessagePort on which the worker posts every step's poses (`AvatarPoses`),
   * now and again for each worker this bridge starts (after `terminate`). */
  connectAvatar(attach: (port: MessagePort) => void): void {
    this.#avatar = attach;
    if (this.#worker) this.#connectAvatar();
  }

  #connectAvatar(): void {
    if (!this.#avatar) return;
    const channel = new MessageChannel();
    // Runs on no session and ends with the worker: nothing to abort.
    this.#send(new AbortController().signal, 'attachAvatar', [channel.port1], [channel.port1]).catch(() => undefined);
    this.#avatar(channel.port2);
  }

  /** Stops the worker now; pending calls reject. The next call starts a fresh one. */
  terminate(reason: unknown = new DOMException('The pipeline worker was stopped.', 'AbortError')): void {
    this.#worker?.terminate();
    this.#worker = undefined;
    for (const p of this.#pending.values()) p.reject(reason);
    this.#pending.clear();
  }

  #call<M extends Method>(signal: AbortSignal, method: M, args: Args<M>, transfer: Transferable[] = []): Promise<Result<M>> {
    return this.#send(signal, method, args, transfer) as Promise<Result<M>>;
  }

  #send(signal: AbortSignal, method: string, args: unknown[], transfer: Transferable[]): Promise<unknown> {
    if (signal.aborted) return Promise.reject(abortError(signal));
    const worker = this.#ensureWorker();
    const id = this.#nextId++;
    return new Promise((resolve, reject) => {
      const onAbort = () => this.terminate(abortError(signal));
      signal.addEventListener('abort', onAbort, { once: true });
      const done = () => signal.removeEventListener('abort', onAbort);
      this.#pending.set(id, {
        resolve: (v) => (done(), resolve(v)),
        reject: (e) => (done(), reject(e)),
      });
      const request: RpcRequest = { id, method, args };
      worker.postMessage(request, transfer);
    });
  }

  #ensureWorker(): Worker {
    if (this.#worker) return this.#worker;
    const worker = this.#createWorker();
    worker.addEventListener('message', (event: MessageEvent<RpcResponse>) => {
      const r = event.data;
      const p = this.#pending.get(r.id);
      if (!p) return;
      this.#pending.delete(r.id);
      if (r.ok) p.resolve(r.value);
      else p.reject(Object.assign(new Error(r.error.message), { name: r.error.name, code: r.error.code }));
    });
    worker.addEventListener('error', (event: ErrorEvent) => {
      // The script failed to load or threw at top level: nothing pending will answer.
      event.preventDefault();
      this.terminate(new Error(`pipeline worker failed: ${event.message || 'could not start'}`));
    });
    this.#worker = worker;
    this.#connectAvatar();
    return worker;
  }
}
