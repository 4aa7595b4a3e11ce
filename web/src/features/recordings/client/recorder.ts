// Records the running capture session into the library: every notification as received
// (with its host time) and every frame the core computed, flushed to IndexedDB every
// `flushEveryMs` (so a crash loses at most that much), with the session's Web Lock held
// so a reload can tell an orphan from a live capture. Watches the storage quota and
// warns before it runs out; a failed write stops the recording with what was stored.
import { Emitter } from '../../../commons/emitter';
import { hostNow } from '../../../shared/clock';
import { NODE_NAMES } from '../../../shared/protocol';
import type { CaptureSession } from '../../live-capture/client/capture-session';
import { LINK_GATEWAY, packRecords, type RawRecord } from '../../live-capture/shared/raw-stream';
import type { Notification } from '../../live-capture/shared/transport';
import { RECORDING_FORMAT, RECORDING_VERSION } from '../shared/recording-file';
import { APP_NAME, APP_VERSION } from '../shared/app-version';
import { storageLeft, type RecordingStore, type SessionEntry } from './recording-store';

export interface RecorderOptions {
  /** Period of IndexedDB writes, ms. */
  flushEveryMs?: number;
  /** Period of quota checks, ms. */
  quotaEveryMs?: number;
  /** Warn when what is left would hold less than this many seconds at the current rate… */
  warnBelowSeconds?: number;
  /** …or less than this many bytes. */
  warnBelowBytes?: number;
}

export interface RecorderWarning {
  kind: 'quota-low' | 'write-failed';
  message: string;
  /** Seconds of recording the storage left would still hold (quota-low). */
  secondsLeft?: number;
}

const linkOf = (n: Notification) => {
  const i = n.node ? (NODE_NAMES as readonly string[]).indexOf(n.node) : -1;
  return i >= 0 ? i : LINK_GATEWAY;
};

interface ActiveRecording {
  entry: SessionEntry;
  /** Host time the recording started (its clock's zero), ms. */
  originMs: number;
  /** Received since the last write. */
  raw: RawRecord[];
  frames: Float32Array[];
  lastUs: number;
  unsubscribe: (() => void)[];
  timer: ReturnType<typeof setInterval>;
  quotaTimer: ReturnType<typeof setInterval>;
  release: () => void;
  /** The chain of writes: one at a time, in order. */
  writes: Promise<void>;
  failed: boolean;
}

export class Recorder {
  readonly warnings = new Emitter<RecorderWarning>();
  /** The entry after each write (duration, sizes), and once more when it stops. */
  readonly progress = new Emitter<SessionEntry>();
  /** The recording stopped by itself (a write failed). */
  readonly stopped = new Emitter<SessionEntry>();

  readonly #store: RecordingStore;
  #opts: Required<RecorderOptions>;
  #active: ActiveRecording | undefined;

  constructor(store: RecordingStore, opts: RecorderOptions = {}) {
    this.#store = store;
    this.#opts = { flushEveryMs: 500, quotaEveryMs: 5000, warnBelowSeconds: 600, warnBelowBytes: 100e6, ...opts };
  }

  get recording(): SessionEntry | undefined {
    return this.#active?.entry;
  }

  /** Starts recording `session` (which must be running) from now on. */
  async start(session: CaptureSession, name?: string): Promise<SessionEntry> {
    if (this.#active) throw new Error('recordings: already recording');
    const opened = session.opened;
    if (!opened || !session.kind) throw new Error('recordings: start a source first');
    const id = crypto.randomUUID();
    const createdMs = Date.now();
    const offsetMs = session.nowMs();
    const config = session.config;
    const entry: SessionEntry = {
      id,
      name: name ?? `${session.kind} ${new Date(createdMs).toLocaleString()}`,
      createdMs,
      state: 'recording',
      chunks: 0,
      notifications: 0,
      frameCount: 0,
      bytes: 0,
      lastUs: 0,
      manifest: {
        format: RECORDING_FORMAT,
        version: RECORDING_VERSION,
        id,
        name: '',
        created_utc: new Date(createdMs).toISOString(),
        duration_s: 0,
        app: { name: APP_NAME, version: APP_VERSION },
        core: { kind: opened.coreKind, protocol_version: opened.protocolVersion },
        model: opened.poseModel ? { ...opened.poseModel } : null,
        source: session.kind,
        body_height_m: config.body_height_m,
        pipeline_config: { ...config },
        calibration: [],
        restarts_us: [],
        session_offset_ms: offsetMs,
        frames: { layout: opened.layout },
        recovered: false,
      },
    };
    entry.manifest.name = entry.name;
    // Everything received from the moment Record is pressed is kept: listening starts
    // now, and the lock and the session's entry are written while it buffers (the first
    // write waits for them).
    let release!: () => void;
    const originMs = hostNow();
    const active: ActiveRecording = {
      entry,
      originMs,
      raw: [],
      frames: [],
      lastUs: 0,
      release: () => release(),
      writes: Promise.resolve(),
      failed: false,
      unsubscribe: [
        session.received.on((n) => {
          if (n === 'restarted') active.entry.manifest.restarts_us.push(active.lastUs);
          else {
            // Times never go back in a raw stream; a replay stamps a notification with its
            // due time, which can be a tick before the recording started.
            const t = Math.max(active.lastUs, Math.round((n.hostTimeMs - originMs) * 1000));
            active.lastUs = t;
            active.raw.push({ timeUs: t, link: linkOf(n), bytes: n.bytes });
          }
        }),
        session.frames.on((f) => active.frames.push(f.frames.subarray(0, f.count * f.layout.stride))),
        session.calibrated.on((c) =>
          active.entry.manifest.calibration.push({
            step: c.step,
            start_ms: c.startMs - offsetMs,
            end_ms: c.endMs - offsetMs,
            ok: c.result.ok,
            ...(c.result.ok ? {} : { reason: c.result.reason }),
          }),
        ),
      ],
      timer: setInterval(() => this.#flush(), this.#opts.flushEveryMs),
      quotaTimer: setInterval(() => void this.#checkQuota(), this.#opts.quotaEveryMs),
    };
    this.#active = active;
    // The lock first: no tab may see the entry as an orphan before it is held.
    active.writes = this.#store
      .holdLock(id, new Promise<void>((r) => (release = r)))
      .then(() => this.#store.put(entry));
    try {
      await active.writes;
    } catch (e) {
      this.#active = undefined;
      clearInterval(active.timer);
      clearInterval(active.quotaTimer);
      active.unsubscribe.forEach((u) => u());
      release?.();
      throw e;
    }
    // Leaving or hiding the page writes what is pending now instead of at the next tick
    // (a reload or a closed tab then loses only what arrives after this).
    const flushNow = () => this.#flush();
    const onVisibility = () => document.visibilityState === 'hidden' && flushNow();
    addEventListener('pagehide', flushNow);
    document.addEventListener('visibilitychange', onVisibility);
    active.unsubscribe.push(
      () => removeEventListener('pagehide', flushNow),
      () => document.removeEventListener('visibilitychange', onVisibility),
    );
    void this.#checkQuota();
    void navigator.storage?.persist?.().catch(() => undefined);
    return entry;
  }

  /** Stops, writes what is pending and marks the session done. */
  async stop(): Promise<SessionEntry | undefined> {
    const a = this.#active;
    if (!a) return undefined;
    this.#flush();
    this.#active = undefined;
    clearInterval(a.timer);
    clearInterval(a.quotaTimer);
    a.unsubscribe.forEach((u) => u());
    await a.writes;
    a.entry = { ...a.entry, state: 'done' };
    await this.#store.put(a.entry).catch(() => undefined);
    a.release();
    this.progress.emit(a.entry);
    return a.entry;
  }

  #flush(): void {
    const a = this.#active;
    if (!a || a.failed || (a.raw.length === 0 && a.frames.length === 0)) return;
    const raw = packRecords(a.raw);
    const total = a.frames.reduce((n, f) => n + f.length, 0);
    const frames = new Float32Array(total);
    let o = 0;
    for (const f of a.frames) (frames.set(f, o), (o += f.length));
    a.raw = [];
    a.frames = [];
    const stride = (a.entry.manifest.frames.layout.stride as number) || 1;
    const entry: SessionEntry = {
      ...a.entry,
      chunks: a.entry.chunks + 1,
      notifications: a.entry.notifications + raw.lengths.length,
      frameCount: a.entry.frameCount + frames.length / stride,
      bytes: a.entry.bytes + raw.bytes.length + raw.lengths.length * 17 + frames.byteLength,
      lastUs: raw.timesUs.length ? raw.timesUs[raw.timesUs.length - 1]! : a.entry.lastUs,
    };
    entry.manifest = { ...entry.manifest, duration_s: entry.lastUs / 1e6 };
    a.entry = entry;
    const seq = entry.chunks - 1;
    a.writes = a.writes
      .then(() => this.#store.append(entry, { id: entry.id, seq, raw, frames }))
      .then(() => this.progress.emit(entry))
      .catch((e: unknown) => {
        a.failed = true;
        const quota = e instanceof DOMException && e.name === 'QuotaExceededError';
        this.warnings.emit({
          kind: 'write-failed',
          message: quota ? 'storage is full: the recording stopped; what was stored is kept' : `could not store the recording: ${e instanceof Error ? e.message : e}`,
        });
        void this.stop().then((s) => s && this.stopped.emit(s));
      });
  }

  async #checkQuota(): Promise<void> {
    const a = this.#active;
    if (!a) return;
    const left = await storageLeft().catch(() => undefined);
    if (left === undefined) return;
    const seconds = a.entry.lastUs / 1e6;
    const rate = seconds > 2 ? a.entry.bytes / seconds : 100e3; // bytes/s; 100 kB/s before there is a measurement
    const secondsLeft = left / rate;
    if (left < this.#opts.warnBelowBytes || secondsLeft < this.#opts.warnBelowSeconds) {
      this.warnings.emit({
        kind: 'quota-low',
        secondsLeft,
        message: `storage is running out: about ${Math.max(0, Math.floor(secondsLeft / 60))} min of recording left (${(left / 1e6).toFixed(0)} MB)`,
      });
    }
  }

  /** The thresholds and periods in use. */
  get options(): Readonly<Required<RecorderOptions>> {
    return this.#opts;
  }

  /** Changes thresholds or periods; periods apply from the next recording. */
  configure(opts: RecorderOptions): void {
    Object.assign(this.#opts, opts);
  }
}

