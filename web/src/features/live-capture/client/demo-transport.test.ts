// The demo transport takes any raw stream (gzip or not) from a URL: here the committed
// demo stream (public/demo, the first in index.json) and a stream made from the protocol
// vectors.
import { readFileSync } from 'node:fs';
import { gzipSync } from 'node:zlib';
import { afterEach, beforeAll, describe, expect, it, vi } from 'vitest';
import { loadRawStreamCodec } from '../../../../../tests/support/raw-stream-codec';
import { LINK_GATEWAY } from '../shared/raw-stream';
import type { LinkEvent, Notification } from '../shared/transport';
import { DemoTransport, loadDemoIndex, maybeGunzip } from './demo-transport';

const vectors = JSON.parse(readFileSync(new URL('../../../../../tests/vectors/protocol.json', import.meta.url), 'utf8')) as {
  valid: { name: string; hex: string }[];
};
const hexBytes = (hex: string) => Uint8Array.from(hex.match(/../g) ?? [], (x) => parseInt(x, 16));
let codec: Awaited<ReturnType<typeof loadRawStreamCodec>>;
beforeAll(async () => {
  codec = await loadRawStreamCodec();
});
const parse = async (file: Uint8Array) => codec.parse(file);
/** A stream of every valid vector, 5 ms apart. */
const vectorStream = () =>
  codec.encode(vectors.valid.map((v, i) => ({ timeUs: i * 5000, link: LINK_GATEWAY, bytes: hexBytes(v.hex) })));

function serve(files: Record<string, Uint8Array | string>) {
  vi.stubGlobal('fetch', async (url: string | URL) => {
    const body = files[new URL(String(url)).pathname];
    return body === undefined ? new Response('missing', { status: 404 }) : new Response(body as BodyInit);
  });
}

/** Plays `url` until `count` notifications arrived (at most 5 s: a loaded machine is slow). */
async function play(url: string, count: number) {
  const t = new DemoTransport(url, parse);
  const got: Notification[] = [];
  const links: LinkEvent[] = [];
  t.onNotification((n) => got.push(n));
  t.onLink((e) => links.push(e));
  await t.connect();
  const end = Date.now() + 5000;
  while (got.length < count && Date.now() < end) await new Promise((r) => setTimeout(r, 10));
  await t.disconnect();
  return { got, links };
}

describe('DemoTransport', () => {
  afterEach(() => vi.unstubAllGlobals());

  it('plays a plain raw stream made from the protocol vectors, in time order, looping', async () => {
    const raw = vectorStream();
    serve({ '/demo/vectors.uipraw': raw });
    const n = vectors.valid.length;
    const { got, links } = await play('http://app.test/demo/vectors.uipraw', 2 * n + 1);
    expect(got.length).toBeGreaterThan(2 * n); // it looped
    expect(Array.from(got[0]!.bytes)).toEqual(Array.from(hexBytes(vectors.valid[0]!.hex)));
    expect(got[0]!.node).toBeUndefined();
    for (let i = 1; i < got.length; i++) expect(got[i]!.hostTimeMs).toBeGreaterThan(got[i - 1]!.hostTimeMs);
    expect(links.map((e) => e.state)).toEqual(expect.arrayContaining(['connecting', 'connected', 'restarted', 'disconnected']));
  });

  it('plays the gzip demo stream shipped in public/demo', async () => {
    const gz = new Uint8Array(readFileSync(new URL('../../../../../public/demo/cmu-02_01.uipraw.gz', import.meta.url)));
    serve({ '/demo/cmu-02_01.uipraw.gz': gz, '/demo/index.json': readFileSync(new URL('../../../../../public/demo/index.json', import.meta.url), 'utf8') });
    const [first] = await loadDemoIndex('http://app.test/');
    expect(first!.file).toBe('cmu-02_01.uipraw.gz');
    const { got } = await play(`http://app.test/demo/${first!.file}`, 6);
    expect(got.length).toBeGreaterThanOrEqual(6);
    expect(got[0]!.bytes[0]).toBe(0x55);
  });

  it('undoes gzip only when the bytes are gzip', async () => {
    const raw = vectorStream();
    expect(Array.from(await maybeGunzip(new Uint8Array(gzipSync(raw))))).toEqual(Array.from(raw));
    expect(await maybeGunzip(raw)).toBe(raw);
  });

  it('fails with a reason on a missing or foreign file', async () => {
    serve({ '/demo/text.uipraw': 'hello' });
    await expect(new DemoTransport('http://app.test/demo/nope.uipraw', parse).connect()).rejects.toThrow(/HTTP 404/);
    const t = new DemoTransport('http://app.test/demo/text.uipraw', parse);
    const states: string[] = [];
    t.onLink((e) => states.push(e.state));
    await expect(t.connect()).rejects.toThrow(/not a raw stream/);
    expect(states).toEqual(['connecting', 'failed']);
  });
});
