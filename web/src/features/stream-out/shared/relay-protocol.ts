// Messages between the app and `uip relay` (docs/stream.md). Pose frames go as binary
// messages (relay-frames.ts); everything else is JSON text. Plain TypeScript.

/** Default WebSocket of `uip relay` (its --listen default). */
export const DEFAULT_RELAY_URL = 'ws://127.0.0.1:39550';

/** What the app asks the relay to send. Targets are the relay's own (its command line). */
export interface StreamChoice {
  vmc: boolean;
  vrchat: boolean;
  /** Also send VRChat's head tracker (aligns the trackers' space with the headset's). */
  vrchat_head: boolean;
  /** The user's standing height, m: positions are scaled by it over the avatar's 1.75 m. */
  height_m: number;
}

export interface RelayOutput {
  protocol: 'vmc' | 'vrchat';
  target: string;
  enabled: boolean;
  sent: number;
  failed: number;
  /** `sending`; `refused`: the target port is closed (no receiver); `off`. */
  receiver: 'sending' | 'refused' | 'off';
  error: string | null;
}

export type FromRelay =
  | { type: 'hello'; relay: string; version: string; targets: { vmc: string; vrchat: string } }
  | {
      type: 'status';
      frames_in: number;
      frames_out: number;
      rate_hz: number;
      queued: number;
      dropped: number;
      rejected: number;
      height_m: number;
      outputs: RelayOutput[];
    }
  | { type: 'error'; message: string };

/** Parses a relay text message; undefined for anything that is not one. */
export function parseFromRelay(text: string): FromRelay | undefined {
  let v: unknown;
  try {
    v = JSON.parse(text);
  } catch {
    return undefined;
  }
  if (typeof v !== 'object' || v === null) return undefined;
  const type = (v as { type?: unknown }).type;
  return type === 'hello' || type === 'status' || type === 'error' ? (v as FromRelay) : undefined;
}
