// Replays a raw stream (docs/recording-format.md) through the same path as a live
// capture: every notification is emitted when its recorded arrival time comes round,
// stamped with that time on the host clock, so the pipeline cannot tell it from a live
// link. (A latency measured from that stamp includes the replay timer's lateness.)
import { Emitter } from '../../../commons/emitter';
import { NODE_NAMES } from '../../../shared/protocol';
import { hostNow } from '../../../shared/clock';
import { LINK_GATEWAY, type RawRecord } from '../shared/raw-stream';
import { abortError, type LinkEvent, type Notification, type Transport } from '../shared/transport';

export interface ReplayOptions {
  /** Playback rate: 1 = real time. Other rates compress host time but not the node
   * clocks inside the packets, so only use them to exercise the UI. */
  speed?: number;
  /** Start again from the beginning at the end (each loop emits a `restarted` link event). */
  loop?: boolean;
  /** Link label in link events. */
  label?: 'replay' | 'demo';
  /** Host clock, ms. */
  clock?: () => number;
  /** The first pass starts this far into the stream (s), as if it had been playing that
   * long: the records before it come at once, stamped with their times (in the past),
   * and the rest in real time. The demo skips its T-pose wait this way. */
  startS?: number;
  /** Timer period, ms: notifications due within one period are emitted together. */
  tickMs?: number;
}

export class ReplayTransport implements Transport {
  readonly kind: 'replay' | 'demo';
  readonly #records: RawRecord[];
  readonly #speed: number;
  readonly #loop: boolean;
  readonly #clock: () => number;
  readonly #tickMs: number;
  readonly #startS: number;
  readonly #notifications = new Emitter<Notification>();
  readonly #linkEvents = new Emitter<LinkEvent>();
  #timer: ReturnType<typeof setTimeout> | undefined;
  #next = 0;
  #startMs = 0;
  #running = false;
  /** Recording length plus one typical record interval, ms (a loop's period at speed 1). */
  readonly #periodMs: number;

  /** `records`: a raw stream's notifications, parsed (by the worker bridge's
   * `parseRawStream`: the page has no reader of its own). */
  constructor(records: RawRecord[], opts: ReplayOptions = {}) {
    this.#records = records;
    if (this.#records.length === 0) throw new Error('replay: the stream has no notifications');
    this.kind = opts.label ?? 'replay';
    this.#speed = opts.speed ?? 1;
    if (!(this.#speed > 0 && Number.isFinite(this.#speed))) throw new RangeError('replay: speed must be > 0');
    this.#loop = opts.loop ?? false;
    this.#clock = opts.clock ?? hostNow;
    this.#tickMs = opts.tickMs ?? 4;
    this.#startS = opts.startS ?? 0;
    if (!(this.#startS >= 0 && Number.isFinite(this.#startS))) throw new RangeError('replay: startS must be >= 0');
    const last = this.#records[this.#records.length - 1]!.timeUs;
    const first = this.#records[0]!.timeUs;
    const gapUs = this.#records.length > 1 ? (last - first) / (this.#records.length - 1) : 10_000;
    this.#periodMs = (last - first + gapUs) / 1000;
  }

  /** Host time at which the current pass reaches `offsetS` seconds after the stream's
   * first record (stream time, as in public/demo/index.json). */
  hostTimeAt(offsetS: number): number {
    return this.#startMs + (this.#records[0]!.timeUs / 1000 + offsetS * 1000) / this.#speed;
  }

  /** Length of one pass at speed 1, ms. */
  get durationMs(): number {
    return this.#periodMs;
  }

  onNotification(listener: (n: Notification) => void) {
    return this.#notifications.on(listener);
  }

  onLink(listener: (e: LinkEvent) => void) {
    return this.#linkEvents.on(listener);
  }

  async connect(signal?: AbortSignal): Promise<void> {
    if (signal?.aborted) throw abortError(signal);
    if (this.#running) return;
    this.#running = true;
    this.#next = 0;
    this.#startMs = this.#clock() - (this.#records[0]!.timeUs / 1000 + this.#startS * 1000) / this.#speed;
    this.#linkEvents.emit({ state: 'connected', link: this.kind });
    this.#tick();
  }

  async disconnect(): Promise<void> {
    if (!this.#running) return;
    this.#running = false;
    clearTimeout(this.#timer);
    this.#timer = undefined;
    this.#linkEvents.emit({ state: 'disconnected', link: this.kind });
  }

  #dueMs(r: RawRecord): number {
    return this.#startMs + r.timeUs / 1000 / this.#speed;
  }

  #tick = () => {
    this.#timer = undefined;
    if (!this.#running) return;
    const now = this.#clock();
    for (;;) {
      const r = this.#records[this.#next];
      if (!r) {
        if (!this.#loop) {
          void this.disconnect();
          return;
        }
        this.#next = 0;
        this.#startMs += this.#periodMs / this.#speed;
        this.#linkEvents.emit({ state: 'restarted', link: this.kind });
        continue;
      }
      const due = this.#dueMs(r);
      if (due > now) break;
      this.#next += 1;
      const node = r.link === LINK_GATEWAY ? undefined : NODE_NAMES[r.link];
      this.#notifications.emit({ bytes: r.bytes, hostTimeMs: due, node });
      if (!this.#running) return;
    }
    const wait = this.#dueMs(this.#records[this.#next]!) - now;
    this.#timer = setTimeout(this.#tick, Math.max(this.#tickMs, wait));
  };
}
