// The app is an installable PWA: after one online visit it reloads, runs the demo and
// records with the network cut (Playwright offline mode, and the server stopped), still
// cross-origin isolated, with the security headers on what the service worker serves.
import assert from 'node:assert/strict';
import { test } from 'node:test';
import { until, useApp, watchErrors } from './support/browser.mjs';

const app = useApp({ bluetooth: false });

test('installable, and after one visit it starts and captures offline', async () => {
  const context = await app.browser.newContext({ viewport: { width: 1280, height: 900 } });
  await context.addInitScript(() => {
    delete Navigator.prototype.bluetooth;
  });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await page.goto(`${app.server.url}?demo=0`);
  // The service worker installed (precached everything) and controls the page.
  await until(page, () => navigator.serviceWorker.controller !== null, null, { timeout: 30_000, what: 'service worker in control' });
  const cached = await page.evaluate(async () => {
    const keys = await caches.keys();
    // Workbox's precache (web/src/sw.ts); files without a hash in their name carry it as ?__WB_REVISION__.
    const cache = await caches.open(keys.find((k) => k.startsWith('workbox-precache')));
    return (await cache.keys()).map((r) => new URL(r.url).pathname);
  });
  for (const path of ['/index.html', '/avatar/body.glb', '/demo/cmu-02_01.uipraw.gz', '/manifest.webmanifest', '/models/uip.onnx']) assert.ok(cached.includes(path), `${path} cached`);
  assert.ok(!cached.some((p) => p.endsWith('.br') || p.endsWith('.md')), 'no precompressed copies or docs cached');
  assert.ok(cached.some((p) => p.endsWith('.wasm')), 'the wasm core cached');
  assert.ok(cached.some((p) => /pipeline\.worker-.*\.js$/.test(p)), 'the worker cached');

  // Installable: Chromium finds the manifest valid and no installability errors.
  const cdp = await context.newCDPSession(page);
  const manifest = await cdp.send('Page.getAppManifest');
  assert.deepEqual(manifest.errors, []);
  assert.match(manifest.url, /manifest\.webmanifest$/);
  const installability = await cdp.send('Page.getInstallabilityErrors');
  // A Playwright context is an incognito profile, where Chromium never offers to install;
  // that is the only objection allowed.
  const objections = installability.installabilityErrors.filter((e) => e.errorId !== 'in-incognito');
  assert.deepEqual(objections, [], JSON.stringify(objections));

  // Cut the network: offline mode, and nothing listening any more.
  await context.setOffline(true);
  await app.server.close();
  app.server = undefined;
  await page.reload();
  await page.getByTestId('recordings').waitFor({ state: 'visible' });
  assert.equal(await page.evaluate(() => crossOriginIsolated), true, 'still cross-origin isolated');
  const csp = await page.evaluate(async () => (await fetch('./')).headers.get('content-security-policy'));
  assert.match(csp ?? '', /frame-ancestors 'none'/, 'the security headers, offline');
  await page.click('#source-demo');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'demo', null, { what: 'demo running offline' });
  await until(
    page,
    () => [...document.querySelectorAll('tr[data-node] [data-col=packets]')].every((c) => Number(c.dataset.value) > 20),
    null,
    { what: 'packets from all six nodes, offline' },
  );
  // And it records.
  await page.click('#rec-start');
  await until(page, () => Number(document.querySelector('[data-testid=rec-status]')?.dataset.duration) >= 1.5, null, { what: 'recording offline' });
  await page.click('#rec-stop');
  await page.locator('[data-testid=rec-list] li[data-id]').first().waitFor();
  assert.deepEqual(errors, []);
  await context.close();
});
