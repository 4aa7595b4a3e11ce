import { afterEach, beforeEach, describe, expect, it, vi } from 'vitest';
import { LINK_GATEWAY, type RawRecord } from '../shared/raw-stream';
import type { LinkEvent, Notification } from '../shared/transport';
import { ReplayTransport } from './replay-transport';

const records: RawRecord[] = [
  { timeUs: 0, link: LINK_GATEWAY, bytes: Uint8Array.of(1) },
  { timeUs: 20_000, link: 4, bytes: Uint8Array.of(2) },
  { timeUs: 40_000, link: 5, bytes: Uint8Array.of(3) },
];

describe('ReplayTransport', () => {
  let now = 1000;
  beforeEach(() => {
    vi.useFakeTimers();
    now = 1000;
  });
  afterEach(() => vi.useRealTimers());
  const advance = async (ms: number) => {
    now += ms;
    await vi.advanceTimersByTimeAsync(ms);
  };

  it('emits each notification at its recorded time, with its link node', async () => {
    const t = new ReplayTransport(records, { clock: () => now, tickMs: 1 });
    const got: Notification[] = [];
    const links: LinkEvent[] = [];
    t.onNotification((n) => got.push(n));
    t.onLink((e) => links.push(e));
    await t.connect();
    expect(got.map((n) => n.bytes[0])).toEqual([1]);
    await advance(19);
    expect(got).toHaveLength(1);
    await advance(1);
    expect(got).toHaveLength(2);
    await advance(20);
    expect(got.map((n) => [n.bytes[0], n.hostTimeMs, n.node])).toEqual([
      [1, 1000, undefined],
      [2, 1020, 'head'],
      [3, 1040, 'pelvis'],
    ]);
    await advance(50);
    expect(links.map((e) => e.state)).toEqual(['connected', 'disconnected']);
  });

  it('loops with a restarted event and keeps host time moving forward', async () => {
    const t = new ReplayTransport(records, { loop: true, label: 'demo', clock: () => now, tickMs: 1 });
    const got: Notification[] = [];
    const links: string[] = [];
    t.onNotification((n) => got.push(n));
    t.onLink((e) => links.push(e.state));
    await t.connect();
    await advance(60); // one period is 40 ms + one 20 ms interval
    expect(links).toEqual(['connected', 'restarted']);
    expect(got.map((n) => n.hostTimeMs)).toEqual([1000, 1020, 1040, 1060]);
    await t.disconnect();
    await advance(100);
    expect(got).toHaveLength(4);
    expect(t.kind).toBe('demo');
  });

  it('starts the first pass partway in: earlier records at once, with their own times', async () => {
    const t = new ReplayTransport(records, { clock: () => now, tickMs: 1, startS: 0.025 });
    const got: Notification[] = [];
    t.onNotification((n) => got.push(n));
    await t.connect();
    expect(got.map((n) => n.hostTimeMs)).toEqual([975, 995]);
    expect(t.hostTimeAt(0.04)).toBe(1015);
    await advance(15);
    expect(got.map((n) => n.hostTimeMs)).toEqual([975, 995, 1015]);
    expect(() => new ReplayTransport(records, { startS: -1 })).toThrow(/startS/);
  });

  it('refuses an empty stream', () => {
    expect(() => new ReplayTransport([])).toThrow(/no notifications/);
  });
});
