// No request leaves the origin: the app, its worker, the wasm core and the demo stream
// all come from where the page came from, during a demo session and a Bluetooth session.
// Every request of the context is intercepted; anything cross-origin is blocked and
// reported.
import assert from 'node:assert/strict';
import { test } from 'node:test';
import { until, useApp, watchErrors } from './support/browser.mjs';
import { installFakeBluetooth } from './support/fake-page.mjs';

const app = useApp();

test('every request is same-origin', async () => {
  const origin = new URL(app.server.url).origin;
  const context = await app.browser.newContext({ serviceWorkers: 'block' });
  await installFakeBluetooth(context, { mode: 'gateway' });
  const seen = [];
  const blocked = [];
  await context.route('**/*', (route) => {
    const url = route.request().url();
    seen.push(url);
    if (new URL(url).origin === origin) return route.continue();
    blocked.push(url);
    return route.abort('blockedbyclient');
  });
  const page = await context.newPage();
  const errors = watchErrors(page);
  // Requests the routing might not see (workers) are still reported as events.
  const events = [];
  page.on('request', (r) => events.push(r.url()));
  page.on('worker', (w) => events.push(w.url()));

  await page.goto(`${app.server.url}?demo=0`);
  await page.click('#source-demo');
  await until(page, () => Number(document.querySelector('tr[data-node=head] [data-col=packets]')?.dataset.value) > 0, null, {
    what: 'demo packets',
  });
  await page.click('#source-gateway');
  await until(page, () => document.querySelector('[data-link=gateway]')?.dataset.state === 'connected', null, { what: 'gateway' });
  await until(page, () => Number(document.querySelector('tr[data-node=left_wrist] [data-col=packets]')?.dataset.value) > 0, null, {
    what: 'gateway packets',
  });
  await page.waitForTimeout(300);

  const all = [...new Set([...seen, ...events, ...app.server.requests.map((p) => origin + p)])];
  const foreign = all.filter((u) => !u.startsWith('data:') && !u.startsWith('blob:') && new URL(u).origin !== origin);
  assert.deepEqual(blocked, [], 'nothing was sent elsewhere');
  assert.deepEqual(foreign, []);
  // The interception saw the requests that matter, the worker's own (wasm) included.
  assert.ok(seen.some((u) => /pipeline\.worker-.*\.js$/.test(u)), 'worker script intercepted');
  assert.ok(seen.some((u) => /\.wasm$/.test(u)), 'wasm core (fetched by the worker) intercepted');
  assert.ok(seen.some((u) => u.endsWith('/demo/cmu-02_01.uipraw.gz')), 'demo stream intercepted');
  // Every request the server got was intercepted, but the page's favicon: Chromium fetches
  // it outside the page and Playwright leaves it out of interception on purpose
  // (microsoft/playwright#7493), so whether routing sees it is a race. It is same-origin
  // either way: the server above got it.
  const favicon = new URL(await page.getAttribute('link[rel=icon]', 'href'), app.server.url).pathname;
  const count = (list, item) => list.filter((x) => x === item).length;
  const unseen = [...new Set(app.server.requests)].filter(
    (path) => path !== favicon && count(app.server.requests, path) > count(seen, origin + path),
  );
  assert.deepEqual(unseen, [], 'every request the server got was intercepted, as often as it got it');
  assert.deepEqual(errors, []);
  await context.close();
});
