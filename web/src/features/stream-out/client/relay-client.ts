// The page's link to `uip relay`: one WebSocket, reconnecting while streaming is on,
// pose frames sent as binary messages and the relay's figures taken in. Sending never
// waits: a frame that finds the socket closed or its buffer full is counted and
// dropped, so a slow or absent relay cannot hold up capture.
import { Emitter } from '../../../commons/emitter';
import type { FromRelay, StreamChoice } from '../shared/relay-protocol';
import { parseFromRelay } from '../shared/relay-protocol';

export type RelayState = 'off' | 'connecting' | 'connected' | 'reconnecting';

/** Bytes the socket may hold unsent before frames are dropped (about 160 frames). */
const MAX_BUFFERED = 64 * 1024;
/** Waits before reconnecting, s; the last repeats. */
const RETRY_S = [0.5, 1, 2, 4, 5];

export interface RelaySnapshot {
  state: RelayState;
  url: string;
  /** Frames handed to the socket since streaming was switched on. */
  sent: number;
  /** Frames dropped here: no connection, or the relay not reading fast enough. */
  dropped: number;
  /** The relay's last figures (while connected). */
  status: Extract<FromRelay, { type: 'status' }> | undefined;
  hello: Extract<FromRelay, { type: 'hello' }> | undefined;
  /** Why the link is down: the relay could not be reached (not running, or this origin
   * refused: a browser does not tell which), or it closed the connection. */
  problem: 'unreachable' | 'closed' | 'invalid-url' | undefined;
  /** The relay's last error message (a refused message, another app taking over). */
  relayError: string | undefined;
  /** Seconds until the next attempt, while reconnecting. */
  retryInS: number | undefined;
}

export class RelayClient {
  readonly changes = new Emitter<RelaySnapshot>();
  #ws: WebSocket | undefined;
  #on = false;
  #attempt = 0;
  #retry: ReturnType<typeof setTimeout> | undefined;
  #snap: RelaySnapshot = { state: 'off', url: '', sent: 0, dropped: 0, status: undefined, hello: undefined, problem: undefined, relayError: undefined, retryInS: undefined };

  constructor(private readonly choice: () => StreamChoice) {}

  get snapshot(): RelaySnapshot {
    return this.#snap;
  }

  /** Starts streaming to the relay at `url` (ws://host:port). */
  start(url: string): void {
    this.stop();
    this.#on = true;
    this.#attempt = 0;
    this.#update({ url, sent: 0, dropped: 0, problem: undefined, relayError: undefined, status: undefined, hello: undefined });
    this.#connect();
  }

  stop(): void {
    this.#on = false;
    clearTimeout(this.#retry);
    const ws = this.#ws;
    this.#ws = undefined;
    ws?.close();
    this.#update({ state: 'off', status: undefined, retryInS: undefined });
  }

  /** Sends the current choice (protocols, height) again, e.g. after the user changed it. */
  sendChoice(): void {
    if (this.#ws?.readyState === WebSocket.OPEN) this.#ws.send(JSON.stringify({ type: 'config', ...this.choice() }));
  }

  /** Sends one relay message of `frameCount` frames, or counts them as dropped. */
  send(message: Float32Array, frameCount: number): void {
    if (!this.#on) return;
    const ws = this.#ws;
    if (!ws || ws.readyState !== WebSocket.OPEN || ws.bufferedAmount > MAX_BUFFERED) {
      this.#snap.dropped += frameCount;
      return;
    }
    ws.send(message);
    this.#snap.sent += frameCount;
  }

  #connect(): void {
    let ws: WebSocket;
    try {
      ws = new WebSocket(this.#snap.url);
    } catch {
      this.#on = false;
      this.#update({ state: 'off', problem: 'invalid-url' });
      return;
    }
    ws.binaryType = 'arraybuffer';
    this.#ws = ws;
    this.#update({ state: this.#attempt === 0 ? 'connecting' : 'reconnecting', retryInS: undefined });
    let opened = false;
    ws.onopen = () => {
      opened = true;
      this.#attempt = 0;
      this.#update({ state: 'connected', problem: undefined });
      this.sendChoice();
    };
    ws.onmessage = (e: MessageEvent) => {
      if (typeof e.data !== 'string') return;
      const msg = parseFromRelay(e.data);
      if (msg?.type === 'status') this.#update({ status: msg });
      else if (msg?.type === 'hello') this.#update({ hello: msg });
      else if (msg?.type === 'error') this.#update({ relayError: msg.message });
    };
    ws.onclose = () => {
      if (this.#ws !== ws) return; // stopped, or replaced
      this.#ws = undefined;
      if (!this.#on) return;
      const delay = RETRY_S[Math.min(this.#attempt, RETRY_S.length - 1)]!;
      this.#attempt += 1;
      this.#update({ state: 'reconnecting', status: undefined, retryInS: delay, problem: opened ? 'closed' : 'unreachable' });
      this.#retry = setTimeout(() => this.#on && this.#connect(), delay * 1000);
    };
  }

  #update(part: Partial<RelaySnapshot>): void {
    this.#snap = { ...this.#snap, ...part };
    this.changes.emit(this.#snap);
  }
}
