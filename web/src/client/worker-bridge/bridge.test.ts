// PipelineBridge against an in-process "worker" (a MessageChannel running worker/rpc.ts).
import { describe, expect, it } from 'vitest';
import { expose } from '../../worker/rpc';
import { PipelineBridge } from './index';
import { packBatch } from '../../features/live-capture/shared/batch';

/** A Worker look-alike whose other end runs `api` through `expose`. */
function fakeWorker(api: Record<string, (...a: never[]) => unknown>, counter: { started: number; terminated: number }) {
  counter.started += 1;
  const { port1, port2 } = new MessageChannel();
  expose(api, port2 as unknown as DedicatedWorkerGlobalScope);
  port2.start();
  port1.start();
  return Object.assign(port1, {
    terminate() {
      counter.terminated += 1;
      port1.close();
      port2.close();
    },
  }) as unknown as Worker;
}

describe('PipelineBridge', () => {
  const slowApi = (log: string[]) => ({
    async open() {
      log.push('open');
      return { layout: { stride: 1, time_s: 0 }, distanceFilter: 'pairs', coreKind: 'pipeline', protocolVersion: 1 };
    },
    async step(batch: { bytes: Uint8Array }) {
      log.push(`step ${batch.bytes.length}`);
      await new Promise((r) => setTimeout(r, 20));
      return { frames: new Float32Array([1, 2, 3]), frameCount: 3 };
    },
    calibrate() {
      throw Object.assign(new Error('core says no'), { code: 'not_ready' });
    },
  });

  it('starts lazily, runs calls in order, transfers batches and frames', async () => {
    const log: string[] = [];
    const c = { started: 0, terminated: 0 };
    const bridge = new PipelineBridge(() => fakeWorker(slowApi(log), c));
    expect(c.started).toBe(0);
    const signal = new AbortController().signal;
    const batch = packBatch([{ bytes: Uint8Array.of(1, 2, 3, 4), hostTimeMs: 0 }], 0);
    const [opened, stepped] = await Promise.all([bridge.open(signal, { model_rate_hz: 60, body_height_m: 1.7 }), bridge.step(signal, batch, 0, false)]);
    expect(c.started).toBe(1);
    expect(log).toEqual(['open', 'step 4']);
    expect(opened.coreKind).toBe('pipeline');
    expect(Array.from(stepped.frames)).toEqual([1, 2, 3]);
    expect(batch.bytes.byteLength).toBe(0); // moved to the worker, not copied
    bridge.terminate();
  });

  it('throws worker errors with their code', async () => {
    const c = { started: 0, terminated: 0 };
    const bridge = new PipelineBridge(() => fakeWorker(slowApi([]), c));
    const err = await bridge.calibrate(new AbortController().signal, 'still', 0, 1).catch((e: unknown) => e);
    expect(err).toBeInstanceOf(Error);
    expect((err as Error).message).toBe('core says no');
    expect((err as Error & { code: string }).code).toBe('not_ready');
    bridge.terminate();
  });

  it('abort terminates the worker and rejects; the next call starts a new one', async () => {
    const c = { started: 0, terminated: 0 };
    const bridge = new PipelineBridge(() => fakeWorker(slowApi([]), c));
    const ac = new AbortController();
    const p = bridge.step(ac.signal, packBatch([], 0), 0, false);
    setTimeout(() => ac.abort(), 5);
    await expect(p).rejects.toMatchObject({ name: 'AbortError' });
    expect(c.terminated).toBe(1);
    await expect(bridge.step(ac.signal, packBatch([], 0), 0, false)).rejects.toMatchObject({ name: 'AbortError' });
    const ok = await bridge.step(new AbortController().signal, packBatch([], 0), 0, false);
    expect(ok.frameCount).toBe(3);
    expect(c.started).toBe(2);
    bridge.terminate();
  });
});

describe('expose', () => {
  it('runs calls in order, but an unordered (stateless) method at once, past a slow one', async () => {
    const log: string[] = [];
    let release!: () => void;
    const api = {
      async open() {
        log.push('open starts');
        await new Promise<void>((r) => (release = r));
        log.push('open ends');
        return 'opened';
      },
      async step() {
        log.push('step');
        return 'stepped';
      },
      async parse() {
        log.push('parse');
        return 'parsed';
      },
    };
    const { port1, port2 } = new MessageChannel();
    expose(api, port2 as unknown as DedicatedWorkerGlobalScope, ['parse']);
    port1.start();
    const answers: string[] = [];
    port1.addEventListener('message', (e: MessageEvent) => answers.push(e.data.value));
    for (const [id, method] of [[1, 'open'], [2, 'step'], [3, 'parse']] as const) port1.postMessage({ id, method, args: [] });
    await new Promise((r) => setTimeout(r, 20));
    expect(log).toEqual(['open starts', 'parse']);
    expect(answers).toEqual(['parsed']);
    release();
    await new Promise((r) => setTimeout(r, 20));
    expect(log).toEqual(['open starts', 'parse', 'open ends', 'step']);
    expect(answers).toEqual(['parsed', 'opened', 'stepped']);
    port1.close();
    port2.close();
  });
});
