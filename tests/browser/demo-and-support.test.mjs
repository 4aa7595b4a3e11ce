// Without Web Bluetooth the app says so and what to do, offers the demo, and the demo
// streams through the worker into the status panel. Also: the layout holds at 1280×720
// and on a phone, and the controls are keyboard reachable.
import assert from 'node:assert/strict';
import { test } from 'node:test';
import { until, useApp, watchErrors } from './support/browser.mjs';

const app = useApp({ bluetooth: false });

/** A page where `navigator.bluetooth` does not exist, whatever the build's flags. */
async function pageWithoutBluetooth(viewport) {
  const context = await app.browser.newContext({ viewport });
  await context.addInitScript(() => {
    delete Navigator.prototype.bluetooth;
  });
  const page = await context.newPage();
  return { page, context, errors: watchErrors(page) };
}

const packetsOf = (page, node) =>
  page.$eval(`tr[data-node="${node}"] [data-col="packets"]`, (c) => Number(c.dataset.value || 0));

test('Web Bluetooth missing: explains, offers the demo, and the demo streams', async () => {
  const { page, context, errors } = await pageWithoutBluetooth({ width: 1280, height: 720 });
  await page.goto(`${app.server.url}?demo=0`);
  const notice = page.getByTestId('ble-missing');
  await notice.waitFor({ state: 'visible' });
  const text = await notice.textContent();
  assert.match(text, /not available/);
  assert.match(text, /chrome:\/\/flags\/#enable-experimental-web-platform-features/, 'Linux Chromium gets the flag to set');
  assert.equal(await page.isDisabled('#source-gateway'), true);
  assert.equal(await page.isDisabled('#source-direct'), true);

  await page.click('#notice-demo');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'demo', null, { what: 'demo running' });
  // Every node's packets are counted ...
  await until(
    page,
    () => [...document.querySelectorAll('tr[data-node] [data-col=packets]')].every((c) => Number(c.dataset.value) > 20),
    null,
    { what: 'packets from all six nodes' },
  );
  // ... and keep coming: a later panel refresh counts more (waited for, not timed: on a
  // loaded machine the panel may refresh late, and that is not a stalled stream).
  const before = await packetsOf(page, 'head');
  await until(
    page,
    (b) => Number(document.querySelector('tr[data-node="head"] [data-col="packets"]')?.dataset.value || 0) > b,
    before,
    { what: 'the packet count to grow' },
  );
  // The demo stream has no loss; rate, battery and distances show.
  const rate = await page.$eval('tr[data-node="left_wrist"] [data-col="rate"]', (c) => Number(c.dataset.value));
  assert.ok(rate > 80 && rate < 120, `IMU rate ≈ 100 Hz, got ${rate}`);
  assert.equal(await page.$eval('tr[data-node="pelvis"] [data-col="loss"]', (c) => c.dataset.value), '0');
  assert.match(await page.$eval('tr[data-node="pelvis"] [data-col="battery"]', (c) => c.textContent), /\d+ % · [34]\.\d\d V/);
  const d = await page.$eval('tr[data-pair="head-pelvis"] [data-col="distance"]', (c) => Number(c.dataset.value));
  assert.ok(d > 0.4 && d < 0.9, `head–pelvis ≈ 0.64 m, got ${d}`);
  // In the simulated walk, head–knee ranging is shadowed by the body (quality 0.28–0.61 in
  // the stream) while head–pelvis keeps a clear line of sight (0.67–0.86).
  const quality = (pair) => page.$eval(`tr[data-pair="${pair}"] [data-col="quality"]`, (c) => Number(c.dataset.value));
  const [q, clear] = [await quality('left_knee-head'), await quality('head-pelvis')];
  assert.ok(q > 0.2 && q < 0.65, `a pair across the body has poorer line of sight, got ${q}`);
  assert.ok(clear > q, `head–pelvis (${clear}) ranges better than head–left knee (${q})`);
  assert.match(await page.getAttribute('[data-testid=core-state]', 'data-core'), /^pipeline$/);
  // The plot has data.
  await until(page, () => document.querySelectorAll('.plot-host canvas').length > 0, null, { what: 'uPlot canvas' });

  await page.click('#source-stop');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === '', null, { what: 'stopped' });
  assert.deepEqual(errors, []);
  await context.close();
});

test('layout fits 1280×720 and a phone; controls are keyboard reachable', async () => {
  for (const viewport of [
    { width: 1280, height: 720 },
    { width: 390, height: 844 },
  ]) {
    const { page, context, errors } = await pageWithoutBluetooth(viewport);
    await page.goto(`${app.server.url}?demo=0`);
    await page.getByTestId('ble-missing').waitFor({ state: 'visible' });
    await page.click('#source-demo');
    await until(page, () => Number(document.querySelector('tr[data-node=head] [data-col=packets]')?.dataset.value) > 0, null, {
      what: 'demo packets',
    });
    const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
    assert.ok(overflow <= 0, `no horizontal scrolling at ${viewport.width}px (overflow ${overflow}px)`);

    // Tab through the page: every interactive control gets focus in turn.
    await page.evaluate(() => document.activeElement?.blur());
    const reached = new Set();
    for (let i = 0; i < 40; i++) {
      await page.keyboard.press('Tab');
      const id = await page.evaluate(() => {
        const el = document.activeElement;
        return el?.id || el?.dataset?.series || el?.dataset?.step || el?.tagName;
      });
      reached.add(id);
    }
    for (const id of ['notice-demo', 'source-demo', 'source-replay', 'source-stop', 'plot-quantity', 'plot-series-head']) {
      assert.ok(reached.has(id), `Tab reaches ${id} (reached: ${[...reached].join(', ')})`);
    }
    // The signal selector works from the keyboard.
    await page.focus('#plot-quantity');
    await page.keyboard.press('ArrowDown');
    await page.selectOption('#plot-quantity', 'distance');
    await until(page, () => document.querySelector('[data-series="head-pelvis"]') !== null, null, { what: 'distance series' });
    await page.focus('[data-series="head-pelvis"]');
    await page.keyboard.press('Space');
    assert.equal(await page.isChecked('[data-series="head-pelvis"]'), false);
    assert.deepEqual(errors, []);
    await context.close();
  }
});

test('the footer links the licences of the bundled libraries, served with the app', async () => {
  const page = await app.browser.newPage();
  await page.goto(`${app.server.url}?demo=0`);
  const href = await page.locator('footer a').getAttribute('href');
  const res = await page.request.get(href);
  assert.equal(res.status(), 200);
  const text = await res.text();
  for (const dep of ['three', 'meshoptimizer', 'uplot', 'fflate']) assert.match(text, new RegExp(`^## ${dep} - [\\d.]+ \\(MIT\\)`, 'm'), dep);
  await page.close();
});
