// A URL anyone can host (docs/deploy.md): web/dist served by
// - a plain static server that sets no headers but Content-Type and Content-Length (as
//   `python3 -m http.server` or a GitHub Pages-like host, as far as the app can tell), and
// - a server with the headers of web/security-headers.json (COOP/COEP and the security
//   headers) that serves the build's precompressed files, as nginx `gzip_static` or
//   Caddy `precompressed` do;
// in both, a cold visit poses the avatar, recording works, and the footer names the mode.
// Also: `vite preview` sends every header, and so does the service worker on the
// header-less host. Prints the mode table and the first-load figures
// (docs/deploy.md, docs/results/performance.md).
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { createReadStream, existsSync, readFileSync, statSync } from 'node:fs';
import { createServer } from 'node:http';
import { extname, join, normalize } from 'node:path';
import { test, after } from 'node:test';
import { launch, until, watchErrors } from './support/browser.mjs';
import { DIST } from './support/server.mjs';

const HEADERS = JSON.parse(readFileSync(new URL('../../web/security-headers.json', import.meta.url)));
const ALL = { ...HEADERS.security, ...HEADERS.isolation };
const TYPES = { '.html': 'text/html', '.js': 'text/javascript', '.css': 'text/css', '.json': 'application/json', '.wasm': 'application/wasm', '.webmanifest': 'application/manifest+json', '.png': 'image/png', '.glb': 'model/gltf-binary' };

/** A free port on 127.0.0.1 (for `vite preview`). */
async function freePort() {
  const s = createServer();
  await new Promise((r) => s.listen(0, '127.0.0.1', r));
  const { port } = s.address();
  await new Promise((r) => s.close(r));
  return port;
}

/**
 * web/dist over HTTP. `headers: false`: Content-Type and Content-Length only, like
 * `python3 -m http.server` or a GitHub Pages-like host as far as the app can tell;
 * `headers: true`: every header of web/security-headers.json. `precompressed`: serves
 * `X.br` for `X` when the browser accepts brotli (nginx `gzip_static`, Caddy
 * `precompressed`). Counts the body bytes it sends (the workers' requests included,
 * which the page's DevTools session does not see).
 */
async function staticServer({ headers, precompressed }) {
  const served = { bytes: 0, files: [] };
  const server = createServer((req, res) => {
    let file = normalize(join(DIST, decodeURIComponent(new URL(req.url, 'http://x').pathname)));
    if (!file.startsWith(DIST)) return void res.writeHead(403).end();
    if (existsSync(file) && statSync(file).isDirectory()) file = join(file, 'index.html');
    if (!existsSync(file)) return void res.writeHead(404).end();
    const head = { ...(headers ? ALL : {}), 'Content-Type': TYPES[extname(file)] ?? 'application/octet-stream' };
    if (precompressed && /\bbr\b/.test(req.headers['accept-encoding'] ?? '') && existsSync(`${file}.br`)) {
      file = `${file}.br`;
      head['Content-Encoding'] = 'br';
      head.Vary = 'Accept-Encoding';
    }
    const size = statSync(file).size;
    served.bytes += size;
    served.files.push(req.url);
    res.writeHead(200, { ...head, 'Content-Length': size });
    createReadStream(file).pipe(res);
  });
  await new Promise((r) => server.listen(0, '127.0.0.1', r));
  return { url: `http://127.0.0.1:${server.address().port}/`, served, close: () => new Promise((r) => (server.close(r), server.closeAllConnections())) };
}

let browser;
after(() => browser?.close());

/** A cold visit (fresh profile): time to the first pose, bytes over the wire, the mode,
 * and what the page can use; then a short recording. */
async function coldVisit({ url, served }) {
  browser ??= await launch({ bluetooth: false });
  const context = await browser.newContext({ viewport: { width: 1280, height: 900 } });
  await context.addInitScript(() => {
    delete Navigator.prototype.bluetooth;
  });
  const page = await context.newPage();
  const errors = watchErrors(page);
  const t0 = Date.now();
  await page.goto(url);
  await until(page, () => (window.uip?.avatar.poses ?? 0) > 0, null, { timeout: 60_000, what: 'first pose' });
  const firstPoseS = (Date.now() - t0) / 1000;
  const firstBytes = served.bytes;
  const files = [...served.files];
  await until(page, () => (window.uip?.avatar.poses ?? 0) > 30, null, { timeout: 30_000, what: 'the avatar posed' });
  await page.waitForTimeout(3000);
  const info = await page.evaluate(() => ({
    mode: document.querySelector('[data-testid=app-mode]')?.dataset.mode,
    modeText: document.querySelector('[data-testid=app-mode]')?.textContent,
    isolated: crossOriginIsolated,
    sharedArrayBuffer: typeof SharedArrayBuffer === 'function',
    memoryMeasurement: typeof performance.measureUserAgentSpecificMemory === 'function',
    latencyMs: window.uip.session.perf.snapshot().latencyMedianMs,
    hardwareThreads: navigator.hardwareConcurrency,
  }));
  // Recording works.
  await page.click('#rec-start');
  await until(page, () => Number(document.querySelector('[data-testid=rec-status]')?.dataset.duration) >= 1.5, null, { what: 'recording' });
  await page.click('#rec-stop');
  await page.locator('[data-testid=rec-list] li[data-id]').first().waitFor();
  return { context, page, errors, firstPoseS, firstBytes, files, ...info };
}

test('served with no headers and with COOP/COEP: poses, records, names its mode; headers in preview and the service worker', { timeout: 300_000 }, async () => {
  const rows = [];
  // 1. No headers, files as they are.
  const plain = await staticServer({ headers: false, precompressed: false });
  const a = await coldVisit(plain);
  assert.equal(a.mode, 'plain');
  assert.equal(a.isolated, false);
  rows.push(['no headers, uncompressed', a]);
  // The service worker adds the security headers on such a host, from the second load.
  await until(a.page, () => navigator.serviceWorker.controller !== null, null, { timeout: 60_000, what: 'service worker in control' });
  const viaWorker = await a.page.evaluate(async () => {
    const names = ['content-security-policy', 'x-content-type-options', 'referrer-policy', 'x-frame-options'];
    const page = await fetch('./');
    const asset = await fetch('manifest.webmanifest');
    return { page: names.map((n) => page.headers.get(n)), asset: names.map((n) => asset.headers.get(n)) };
  });
  const wantSecurity = Object.values(HEADERS.security);
  assert.deepEqual(viaWorker.page, wantSecurity, 'the page as the service worker serves it');
  assert.deepEqual(viaWorker.asset, wantSecurity, 'a precached file as the service worker serves it');
  assert.deepEqual(a.errors, []);
  await a.context.close();
  await plain.close();

  // 2. Every header: uncompressed, then the build's precompressed files.
  for (const precompressed of [false, true]) {
    const full = await staticServer({ headers: true, precompressed });
    const b = await coldVisit(full);
    assert.equal(b.mode, 'isolated');
    assert.equal(b.isolated, true);
    rows.push([`COOP/COEP + security headers, ${precompressed ? 'precompressed (brotli)' : 'uncompressed'}`, b]);
    assert.deepEqual(b.errors, []);
    await b.context.close();
    await full.close();
  }

  // 3. vite preview (`npm start`) sends every header.
  const port = await freePort();
  const preview = spawn('npx', ['vite', 'preview', '--port', String(port), '--strictPort', '--host', '127.0.0.1'], { stdio: 'ignore', detached: true });
  try {
    let res;
    for (let k = 0; k < 200 && !res; k++) {
      res = await fetch(`http://127.0.0.1:${port}/`).catch(() => undefined);
      if (!res) await new Promise((r) => setTimeout(r, 100));
    }
    assert.ok(res?.ok, 'vite preview answered');
    for (const [name, value] of Object.entries(ALL)) assert.equal(res.headers.get(name), value, `vite preview: ${name}`);
  } finally {
    process.kill(-preview.pid);
  }

  console.log('| served | mode | SharedArrayBuffer | memory measurement | cold first pose | bytes to first pose | latency median |');
  console.log('|---|---|---|---|---|---|---|');
  for (const [name, r] of rows) {
    console.log(`| ${name} | ${r.mode} | ${r.sharedArrayBuffer ? 'yes' : 'no'} | ${r.memoryMeasurement ? 'yes' : 'no'} | ${r.firstPoseS.toFixed(2)} s | ${(r.firstBytes / 1e6).toFixed(2)} MB | ${r.latencyMs.toFixed(1)} ms |`);
  }
  assert.ok(rows.every(([, r]) => r.files.some((u) => u.endsWith('.onnx'))), 'the pose model (fetched by the worker) is counted');
  assert.ok(rows[2][1].firstBytes < 0.7 * rows[1][1].firstBytes, 'precompression cuts the first load');
});
