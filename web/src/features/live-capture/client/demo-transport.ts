// The demo: a raw stream shipped in public/demo/ (see public/demo/README.md), fetched
// from this origin and replayed in real time, looping. Works without Web Bluetooth.
import type { CalibrationWindow, LinkEvent, Notification, Transport } from '../shared/transport';
import { abortError } from '../shared/transport';
import { looksLikeRawStream, type RawRecord } from '../shared/raw-stream';
import { ReplayTransport } from './replay-transport';
import { Emitter } from '../../../commons/emitter';

/** One entry of public/demo/index.json. */
export interface DemoEntry {
  /** File name inside demo/. */
  file: string;
  /** Human title. */
  title: string;
  /** Where the stream comes from and under which licence. */
  source: string;
  /** The still T-pose at the stream's start, seconds from its first record. */
  calibration?: { still_s: [number, number] };
}

/** Reads the demo list (public/demo/index.json). */
export async function loadDemoIndex(baseUrl: string, signal?: AbortSignal): Promise<DemoEntry[]> {
  const res = await fetch(new URL('demo/index.json', baseUrl), { signal });
  if (!res.ok) throw new Error(`demo list: HTTP ${res.status}`);
  const json = (await res.json()) as { streams?: DemoEntry[] };
  return json.streams ?? [];
}

/** Undoes gzip when the bytes are gzip (a server may also have undone it already). */
export async function maybeGunzip(bytes: Uint8Array): Promise<Uint8Array> {
  if (bytes[0] !== 0x1f || bytes[1] !== 0x8b) return bytes;
  const stream = new Blob([bytes as BlobPart]).stream().pipeThrough(new DecompressionStream('gzip'));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

/** Reads a raw stream file (the worker bridge's `parseRawStream`, unpacked). */
export type RawStreamParser = (file: Uint8Array, signal?: AbortSignal) => Promise<RawRecord[]>;

export class DemoTransport implements Transport {
  readonly kind = 'demo' as const;
  readonly #url: string;
  readonly #parse: RawStreamParser;
  readonly #notifications = new Emitter<Notification>();
  readonly #linkEvents = new Emitter<LinkEvent>();
  readonly #calibrationWindows = new Emitter<CalibrationWindow>();
  readonly #still: [number, number] | undefined;
  #replay: ReplayTransport | undefined;

  /** `url`: a raw stream (optionally gzip), usually `demo/<file>` on this origin;
   * `parse`: the raw-stream reader (the wasm core's, through the worker bridge);
   * `entry`: its index.json entry (its still T-pose window calibrates each pass). */
  constructor(url: string | URL, parse: RawStreamParser, entry?: Pick<DemoEntry, 'calibration'>) {
    this.#url = String(url);
    this.#parse = parse;
    this.#still = entry?.calibration?.still_s;
  }

  /** Host time at which the current pass reaches `offsetS` s of stream time (NaN before connect). */
  hostTimeAt(offsetS: number): number {
    return this.#replay ? this.#replay.hostTimeAt(offsetS) : Number.NaN;
  }

  onCalibrationWindow(listener: (w: CalibrationWindow) => void) {
    return this.#calibrationWindows.on(listener);
  }

  /** The current pass's still T-pose: the still and T-pose steps, as the training data's. */
  #announceCalibration(replay: ReplayTransport) {
    if (!this.#still) return;
    const [a, b] = this.#still;
    this.#calibrationWindows.emit({ startMs: replay.hostTimeAt(a), endMs: replay.hostTimeAt(b), steps: ['still', 'tpose'] });
  }

  onNotification(listener: (n: Notification) => void) {
    return this.#notifications.on(listener);
  }

  onLink(listener: (e: LinkEvent) => void) {
    return this.#linkEvents.on(listener);
  }

  async connect(signal?: AbortSignal): Promise<void> {
    if (this.#replay) return;
    this.#linkEvents.emit({ state: 'connecting', link: 'demo' });
    try {
      const res = await fetch(this.#url, { signal });
      if (!res.ok) throw new Error(`demo stream ${this.#url}: HTTP ${res.status}`);
      const bytes = await maybeGunzip(new Uint8Array(await res.arrayBuffer()));
      if (!looksLikeRawStream(bytes)) throw new Error(`demo stream ${this.#url}: not a raw stream`);
      const records = await this.#parse(bytes, signal);
      if (signal?.aborted) throw abortError(signal);
      // The first pass starts at the end of its still T-pose: those seconds go to the core
      // at once and calibrate it, so the first pose does not wait for them in real time
      // (a cold visit's first pose, docs/deploy.md). Later passes play them.
      const replay = new ReplayTransport(records, { loop: true, label: 'demo', startS: this.#still?.[1] ?? 0 });
      replay.onNotification((n) => this.#notifications.emit(n));
      replay.onLink((e) => {
        this.#linkEvents.emit(e);
        if (e.state === 'restarted') this.#announceCalibration(replay);
      });
      this.#replay = replay;
      await replay.connect(signal);
      this.#announceCalibration(replay);
    } catch (e) {
      this.#linkEvents.emit({ state: 'failed', link: 'demo', error: e instanceof Error ? e : new Error(String(e)) });
      throw e;
    }
  }

  async disconnect(): Promise<void> {
    const r = this.#replay;
    this.#replay = undefined;
    await r?.disconnect();
  }
}
