// The one way packets enter the app. Web Bluetooth (gateway or direct), a replayed raw
// stream and the demo all implement `Transport`; the capture session neither knows nor
// cares which one it has.
import type { Unsubscribe } from '../../../commons/emitter';

/** One BLE notification (or a replayed one). */
export interface Notification {
  /** The notification value: one or more whole `uip-proto` packets. */
  bytes: Uint8Array;
  /** Arrival time, ms on the shared host clock (`hostNow()`). */
  hostTimeMs: number;
  /** Node of the link it came through (direct mode); absent for a gateway link. */
  node?: string;
}

/** State of one link (one BLE device, or the whole replay). */
export type LinkState = 'connecting' | 'connected' | 'reconnecting' | 'disconnected' | 'failed' | 'restarted';

/** A change of a link's state. */
export interface LinkEvent {
  state: LinkState;
  /** Stable label of the link: the node name, `gateway`, `replay` or `demo`. */
  link: string;
  /** Node served by this link, when it serves exactly one. */
  node?: string;
  /** Reconnection attempt, 1-based (state `reconnecting`). */
  attempt?: number;
  /** Delay before that attempt, ms (state `reconnecting`). */
  retryInMs?: number;
  /** What went wrong (states `reconnecting`, `failed`). */
  error?: Error;
}

/** Which implementation a transport is. */
export type TransportKind = 'ble-gateway' | 'ble-direct' | 'replay' | 'demo';

export interface Transport {
  readonly kind: TransportKind;
  /**
   * Opens the link(s) and starts streaming. For Web Bluetooth this may open the
   * browser's device chooser, so call it from a user gesture. Rejects when no link could
   * be opened (the error says why; an aborted `signal` rejects with an AbortError).
   */
  connect(signal?: AbortSignal): Promise<void>;
  /** Stops streaming and closes every link; no reconnection afterwards. */
  disconnect(): Promise<void>;
  /** Every notification, in arrival order per link. */
  onNotification(listener: (n: Notification) => void): Unsubscribe;
  /** Link state changes (`restarted`: a replay looped, node clocks and sequence numbers jump back). */
  onLink(listener: (e: LinkEvent) => void): Unsubscribe;
  /**
   * Streams that carry their own calibration (the demo: its wearer stands still in a
   * T-pose before moving) announce, once per pass, the window the pipeline calibrates
   * over, the way the training data was calibrated. Live links have none.
   */
  onCalibrationWindow?(listener: (w: CalibrationWindow) => void): Unsubscribe;
}

/** A window of a stream to calibrate over, host clock, with the steps to run on it. */
export interface CalibrationWindow {
  startMs: number;
  endMs: number;
  steps: readonly ('still' | 'tpose' | 'heading')[];
}

/** The error an aborted operation rejects with (a DOMException named AbortError). */
export function abortError(signal?: AbortSignal): unknown {
  return signal?.reason ?? new DOMException('The operation was aborted.', 'AbortError');
}
