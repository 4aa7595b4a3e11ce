// Gateway and direct modes end to end through an injected fake navigator.bluetooth whose
// nodes stream real wire-format packets: the status panel counts every packet per node,
// shows loss, and shows a dropped link reconnecting by itself.
import assert from 'node:assert/strict';
import { test } from 'node:test';
import { recordStates, until, useApp, watchErrors } from './support/browser.mjs';
import { installFakeBluetooth } from './support/fake-page.mjs';

const NODES = ['left_wrist', 'right_wrist', 'left_knee', 'right_knee', 'head', 'pelvis'];

const app = useApp();

async function openApp(config) {
  const context = await app.browser.newContext({ viewport: { width: 1280, height: 720 } });
  await installFakeBluetooth(context, config);
  const page = await context.newPage();
  const errors = watchErrors(page);
  await page.goto(`${app.server.url}?demo=0`);
  return { page, context, errors };
}

/** Packets and losses per node, as the status table shows them. */
const uiCounts = (page) =>
  page.evaluate(() =>
    Object.fromEntries(
      [...document.querySelectorAll('tr[data-node]')].map((r) => [
        r.dataset.node,
        {
          packets: Number(r.querySelector('[data-col=packets]').dataset.value || 0),
          lost: Number(r.querySelector('[data-col=loss]').dataset.value || 0),
        },
      ]),
    ),
  );

/** Stops the fake's stream and waits until the UI has counted everything it sent. */
async function settleAndCompare(page) {
  await page.evaluate(() => window.__fakeBluetooth.stop());
  const sent = await page.evaluate(() => ({ sent: window.__fakeBluetooth.sent, skipped: window.__fakeBluetooth.skipped }));
  await until(
    page,
    (s) =>
      [...document.querySelectorAll('tr[data-node]')].every(
        (r) => Number(r.querySelector('[data-col=packets]').dataset.value || 0) === s[r.dataset.node],
      ),
    sent.sent,
    { what: `UI packet counts = sent ${JSON.stringify(sent.sent)}` },
  );
  return { ...sent, ui: await uiCounts(page) };
}

test('gateway: one prompt, command 2, every node counted, a dropped link reconnects', async () => {
  const { page, context, errors } = await openApp({ mode: 'gateway' });
  assert.equal(await page.getByTestId('ble-missing').isVisible(), false, 'no Web Bluetooth notice');
  await page.click('#source-gateway');
  await until(page, () => document.querySelector('[data-link=gateway]')?.dataset.state === 'connected', null, { what: 'gateway connected' });
  assert.deepEqual(await page.evaluate(() => window.__fakeBluetooth.commands), [{ device: 'UIP-pelvis', command: 2 }]);
  // The link can be up before the core has loaded: the session is active once both are.
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'ble-gateway', null, { what: 'gateway session' });
  await until(
    page,
    () => [...document.querySelectorAll('tr[data-node] [data-col=packets]')].every((c) => Number(c.dataset.value) > 10),
    null,
    { what: 'packets from all six nodes through the gateway' },
  );

  // Cut the link: the app shows it reconnecting, then back, then packets flow again.
  const gatewayStates = await recordStates(page, '[data-link=gateway]', 'data-state');
  await page.evaluate(() => window.__fakeBluetooth.drop('pelvis', 300));
  await until(
    page,
    () => {
      const li = document.querySelector('[data-link=gateway]');
      return li?.dataset.state === 'connected' && li.dataset.reconnects === '1';
    },
    null,
    { what: 'reconnected once' },
  );
  const states = await gatewayStates();
  const reconnecting = states.find((s) => s.value === 'reconnecting');
  assert.ok(reconnecting, `reconnecting was shown (states: ${JSON.stringify(states)})`);
  assert.match(reconnecting.text, /reconnecting \(attempt 1, in \d\.\d s\)/);
  const sequence = states.map((s) => s.value).filter((v, i, a) => i === 0 || a[i - 1] !== v);
  assert.deepEqual(sequence, ['connected', 'reconnecting', 'connected'], 'one drop, one reconnection, no flicker');
  assert.match(await page.textContent('[data-link=gateway]'), /1 reconnections/);
  const commands = await page.evaluate(() => window.__fakeBluetooth.commands.map((c) => c.command));
  assert.deepEqual(commands, [2, 2], 'streaming is requested again after reconnecting');
  const before = (await uiCounts(page)).head.packets;
  await until(page, (b) => Number(document.querySelector('tr[data-node=head] [data-col=packets]').dataset.value) > b + 10, before, {
    what: 'packets after reconnecting',
  });

  const { sent, ui } = await settleAndCompare(page);
  for (const n of NODES) assert.equal(ui[n].packets, sent[n], `${n}: every packet sent is counted`);
  assert.deepEqual(errors, []);
  await context.close();
});

test('direct: one prompt per node, command 1, loss shown, a node reconnects, devices remembered', async () => {
  const { page, context, errors } = await openApp({ mode: 'direct', dropImuEvery: 10, dropNode: 'left_knee' });
  await page.click('#source-direct'); // nothing granted yet: prompts for the first node
  await until(page, () => document.querySelector('[data-link=left_wrist]')?.dataset.state === 'connected', null, { what: 'first node' });
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'ble-direct', null, { what: 'direct session' });
  const addNode = page.locator('#source-add-node');
  assert.equal(await addNode.isVisible(), true);
  for (const n of NODES.slice(1)) {
    await addNode.click();
    await until(page, (node) => document.querySelector(`[data-link=${node}]`)?.dataset.state === 'connected', n, { what: `${n} connected` });
  }
  const commands = await page.evaluate(() => window.__fakeBluetooth.commands);
  assert.deepEqual(
    commands,
    NODES.map((n) => ({ device: `UIP-${n}`, command: 1 })),
  );
  for (const n of NODES) {
    assert.equal(await page.getAttribute(`tr[data-node=${n}] [data-col=link]`, 'data-value'), 'connected', `${n} row shows its link`);
  }

  // Drop the head's link.
  const headStates = await recordStates(page, 'tr[data-node=head] [data-col=link]', 'data-value');
  await page.evaluate(() => window.__fakeBluetooth.drop('head', 300));
  await until(
    page,
    () => {
      const c = document.querySelector('tr[data-node=head] [data-col=link]');
      return c?.dataset.value === 'connected' && c.dataset.reconnects === '1';
    },
    null,
    { what: 'head reconnected' },
  );
  const seen = (await headStates()).map((s) => s.value);
  assert.ok(seen.includes('reconnecting'), `head's row showed reconnecting (${seen.join(' → ')})`);
  assert.match(await page.textContent('tr[data-node=head] [data-col=link]'), /connected · 1 reconnections/);
  assert.equal(await page.getAttribute('tr[data-node=pelvis] [data-col=link]', 'data-reconnects'), '0', 'other links untouched');
  const headBefore = (await uiCounts(page)).head.packets;
  await until(page, (b) => Number(document.querySelector('tr[data-node=head] [data-col=packets]').dataset.value) > b + 5, headBefore, {
    what: 'head streams again',
  });
  // The head's samples stopped for the drop and the reconnection (well over the 0.25 s
  // the core bridges): its heading is no longer trusted, and the panel says so and why.
  const notice = await until(page, () => document.querySelector('[data-testid=heading-notices] li[data-node=head]')?.textContent, null, {
    what: "the head's heading notice",
  });
  assert.match(notice, /^Head: heading (lost|re-estimated against the \w+|kept as it was) after a \d+\.\d s gap/);
  assert.notEqual(await page.getAttribute('tr[data-node=head]', 'data-heading'), 'trusted', 'the head row is marked');
  const others = await page.evaluate(() => [...document.querySelectorAll('[data-testid=heading-notices] li')].map((li) => li.dataset.node));
  assert.ok(!others.includes('left_knee'), `the left knee's 20 ms losses are bridged, not a lost heading (${others})`);

  const { sent, skipped, ui } = await settleAndCompare(page);
  for (const n of NODES) assert.equal(ui[n].packets, sent[n], `${n}: every packet sent is counted`);
  assert.ok(skipped.left_knee > 0);
  assert.equal(ui.left_knee.lost, skipped.left_knee, 'left knee: every skipped sequence number counted as lost');
  assert.equal(ui.right_knee.lost, 0);
  const signal = await page.getAttribute('tr[data-node=left_knee] [data-col=signal]', 'data-value');
  assert.ok(signal === '' || Number(signal) <= 1, 'signal is a share');

  // A new session reopens the six granted devices without a prompt (getDevices).
  await page.evaluate(() => window.__fakeBluetooth.start());
  await page.click('#source-stop');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === '', null, { what: 'stopped' });
  assert.equal(await page.evaluate(() => window.__fakeBluetooth.commands.at(-1).command), 0, 'streaming stopped on disconnect');
  await page.click('#source-direct');
  await until(page, () => document.querySelectorAll('.link-list li[data-state=connected]').length === 6, null, {
    what: 'six remembered nodes reconnected',
  });
  assert.equal(await page.evaluate(() => window.__fakeBluetooth.granted.length), 6, 'no new device was granted');
  assert.deepEqual(errors, []);
  await context.close();
});
