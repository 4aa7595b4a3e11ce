import { describe, expect, it } from 'vitest';
import { Emitter } from '../../../commons/emitter';
import { forEachInBatch, type NotificationBatch } from '../shared/batch';
import type { LinkEvent, Notification, Transport } from '../shared/transport';
import { CaptureSession, type SessionBridge } from './capture-session';

function fakeTransport() {
  const notes = new Emitter<Notification>();
  const links = new Emitter<LinkEvent>();
  const t: Transport & { notes: typeof notes; linkEv: typeof links; connected: boolean } = {
    kind: 'replay',
    notes,
    linkEv: links,
    connected: false,
    async connect() {
      t.connected = true;
      links.emit({ state: 'connected', link: 'replay' });
    },
    async disconnect() {
      t.connected = false;
    },
    onNotification: (l) => notes.on(l),
    onLink: (l) => links.on(l),
  };
  return t;
}

function fakeBridge(log: string[]) {
  const b: SessionBridge = {
    async open() {
      log.push('open');
      return { layout: { stride: 1, time_s: 0 }, distanceFilter: 'pairs', coreKind: 'pipeline', protocolVersion: 1 };
    },
    async step(_s, batch: NotificationBatch, nowMs, wantStats) {
      const got: string[] = [];
      forEachInBatch(batch, (bytes, t) => got.push(`${bytes[0]}@${t}`));
      if (got.length) log.push(`step ${got.join(',')}`);
      return {
        frames: new Float32Array([nowMs / 1000]),
        frameCount: 1,
        stats: wantStats ? { nodes: [], pairs: [], decode_errors: {} } : undefined,
        timing: { coreMs: 0, modelMs: 0, posedFrames: 0, startMs: nowMs, endMs: nowMs },
      };
    },
    async calibrate(_s, step) {
      return { ok: false, step, reason: 'no' };
    },
  };
  return b;
}

const wait = (ms: number) => new Promise((r) => setTimeout(r, ms));

describe('CaptureSession', () => {
  it('batches notifications with session-relative times, emits frames and stats', async () => {
    let now = 10_000;
    const log: string[] = [];
    const s = new CaptureSession(fakeBridge(log), { tickMs: 5, statsEveryMs: 0, clock: () => now });
    const t = fakeTransport();
    let frames = 0;
    let stats = 0;
    s.frames.on((f) => (frames += f.count));
    s.stats.on(() => stats++);
    const opened = await s.start(t);
    expect(opened.coreKind).toBe('pipeline');
    expect(t.connected).toBe(true);
    t.notes.emit({ bytes: Uint8Array.of(7), hostTimeMs: 10_012 });
    t.notes.emit({ bytes: Uint8Array.of(8), hostTimeMs: 10_015 });
    now = 10_020;
    await wait(30);
    // Each notification goes to the worker at once, the second without waiting for the
    // first one's answer. Times are session-relative.
    expect(log.slice(1, 3)).toEqual(['step 7@12', 'step 8@15']);
    expect(frames).toBeGreaterThan(0);
    expect(stats).toBeGreaterThan(0);
    await s.stop();
    expect(t.connected).toBe(false);
  });

  it('posts new data while earlier steps are unanswered, at most four, and emits their frames in order', async () => {
    const posted: number[] = [];
    const answers: (() => void)[] = [];
    const bridge: SessionBridge = {
      ...fakeBridge([]),
      step(_s, batch: NotificationBatch, nowMs) {
        forEachInBatch(batch, (bytes) => posted.push(bytes[0]!));
        return new Promise((resolve) =>
          answers.push(() =>
            resolve({ frames: new Float32Array([nowMs]), frameCount: 1, timing: { coreMs: 0, modelMs: 0, posedFrames: 0, startMs: nowMs, endMs: nowMs } }),
          ),
        );
      },
    };
    let now = 0;
    const s = new CaptureSession(bridge, { tickMs: 1_000, clock: () => now });
    const t = fakeTransport();
    const frameTimes: number[] = [];
    s.frames.on((f) => frameTimes.push(f.frames[0]!));
    await s.start(t);
    for (let i = 1; i <= 6; i++) {
      now = i;
      t.notes.emit({ bytes: Uint8Array.of(i), hostTimeMs: i });
    }
    // Four steps went out unanswered; the other two notifications wait for an answer.
    expect(posted).toEqual([1, 2, 3, 4]);
    answers.shift()!();
    await wait(0);
    expect(posted).toEqual([1, 2, 3, 4, 5, 6]);
    while (answers.length) {
      answers.shift()!();
      await wait(0);
    }
    expect(frameTimes).toEqual([...frameTimes].sort((a, b) => a - b));
    expect(frameTimes.length).toBe(5);
    await s.stop();
  });

  it('reopens the core when a replay restarts, after stepping what came before', async () => {
    const log: string[] = [];
    const s = new CaptureSession(fakeBridge(log), { tickMs: 5, clock: () => 0 });
    const t = fakeTransport();
    await s.start(t);
    t.notes.emit({ bytes: Uint8Array.of(1), hostTimeMs: 0 });
    t.linkEv.emit({ state: 'restarted', link: 'replay' });
    t.notes.emit({ bytes: Uint8Array.of(2), hostTimeMs: 0 });
    await wait(30);
    expect(log.slice(0, 4)).toEqual(['open', 'step 1@0', 'open', 'step 2@0']);
    await s.stop();
  });

  it('counts reconnections per link', async () => {
    const s = new CaptureSession(fakeBridge([]), { tickMs: 50 });
    const t = fakeTransport();
    const seen: string[] = [];
    s.links.on((ls) => seen.push(ls.map((l) => `${l.link}:${l.state}:${l.reconnects}`).join()));
    await s.start(t);
    t.linkEv.emit({ state: 'reconnecting', link: 'replay', attempt: 1, retryInMs: 500 });
    t.linkEv.emit({ state: 'connected', link: 'replay' });
    expect(seen).toEqual(['replay:connected:0', 'replay:reconnecting:0', 'replay:connected:1']);
    await s.stop();
    expect(seen.at(-1)).toBe('replay:disconnected:1');
  });

  it('stops and reports when the worker fails', async () => {
    const bridge = fakeBridge([]);
    bridge.step = async () => {
      throw new Error('worker crashed');
    };
    const s = new CaptureSession(bridge, { tickMs: 5 });
    const t = fakeTransport();
    const failures: string[] = [];
    s.failures.on((e) => failures.push(e.message));
    await s.start(t);
    await wait(30);
    expect(failures).toEqual(['worker crashed']);
    expect(t.connected).toBe(false);
    expect(s.kind).toBeUndefined();
  });

  it('rejects and cleans up when connecting fails', async () => {
    const s = new CaptureSession(fakeBridge([]));
    const t = fakeTransport();
    t.connect = async () => {
      throw new Error('User cancelled the requestDevice() chooser.');
    };
    await expect(s.start(t)).rejects.toThrow(/cancelled/);
    expect(s.kind).toBeUndefined();
  });
});
