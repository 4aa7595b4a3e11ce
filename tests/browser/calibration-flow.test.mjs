// The guided calibration end to end, in the app with a fake Bluetooth gateway whose six
// nodes stream real wire-format packets: a still step while the nodes swing is refused
// with the core's reason (which node moved); then, with the nodes held still in a T-pose
// (each accelerometer reads gravity as its nominal mount on body.json's T-pose body
// would), "Calibrate" walks still -> T-pose -> heading, each applied, and the pose model
// starts posing the avatar.
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { test } from 'node:test';
import { recordStates, until, useApp, watchErrors } from './support/browser.mjs';
import { installFakeBluetooth } from './support/fake-page.mjs';

const body = JSON.parse(readFileSync(new URL('../../core-rs/crates/uip-body/data/body.json', import.meta.url)));
const COUNTS_PER_G = 2048; // ±16 g range, 16-bit

/** v rotated by the inverse of unit quaternion q (x, y, z, w). */
function rotateInverse([x, y, z, w], v) {
  const [qx, qy, qz] = [-x, -y, -z];
  const t = [2 * (qy * v[2] - qz * v[1]), 2 * (qz * v[0] - qx * v[2]), 2 * (qx * v[1] - qy * v[0])];
  return [
    v[0] + w * t[0] + (qy * t[2] - qz * t[1]),
    v[1] + w * t[1] + (qz * t[0] - qx * t[2]),
    v[2] + w * t[2] + (qx * t[1] - qy * t[0]),
  ];
}

// At rest an accelerometer reads +1 g straight up (world +y); in the T-pose each segment
// frame is the world's, so the sensor reads that through its mount (sensor -> segment).
const stillAccCounts = Object.fromEntries(
  body.sensors.map((s) => [s.sensor, rotateInverse(s.rotation_xyzw, [0, COUNTS_PER_G, 0])]),
);

const app = useApp();

test('calibration: a step with moving nodes is refused and says why; still -> T-pose -> heading then applies', async () => {
  const context = await app.browser.newContext({ viewport: { width: 1280, height: 720 } });
  await installFakeBluetooth(context, { mode: 'gateway', stillAccCounts });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await page.goto(`${app.server.url}?demo=0`);
  await page.click('#source-gateway');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'ble-gateway', null, { what: 'gateway connected' });
  const status = await recordStates(page, '[data-testid=calibration-status]', 'data-result');

  // 1. The nodes swing: the still step is refused, naming the node and what to do.
  await page.click('button[data-step=still]');
  await until(page, () => document.querySelector('[data-testid=calibration-status]')?.dataset.result, null, { timeout: 15_000, what: 'still step answered' });
  const refused = await page.getByTestId('calibration-status').textContent();
  assert.match(refused, /Stand still: not applied: the \w+ node moved .*hold still and repeat/, refused);
  assert.equal(await page.getByTestId('calibration-status').getAttribute('data-result'), 'refused');
  assert.equal(await page.evaluate(() => window.uip.avatar.poses), 0, 'no pose before a T-pose');

  // 2. Held still in a T-pose: the guided walk applies all three steps.
  await page.evaluate(() => window.__fakeBluetooth.setMotion('still'));
  const seen = (await status()).length;
  await page.click('button[data-step=all]');
  // The walk ends with the heading step's answer, or earlier with a refusal.
  const deadline = Date.now() + 40_000;
  for (;;) {
    const after = (await status()).slice(seen).map((s) => s.text);
    if (after.some((t) => /Face forward: done|not applied/.test(t))) break;
    assert.ok(Date.now() < deadline, `the guided walk did not finish: ${after.join(' | ')}`);
    await page.waitForTimeout(200);
  }
  const texts = (await status()).slice(seen).map((s) => s.text);
  console.log(texts.filter((t) => /done|not applied/.test(t)).join(' | '));
  assert.ok(texts.some((t) => t === 'Stand still: done.'), 'still applied');
  assert.ok(texts.some((t) => t === 'T-pose: done.'), `T-pose applied: ${texts.join(' | ')}`);
  assert.match(await page.getByTestId('calibration-status').textContent(), /Face forward: done\./);
  // Each step counted down, then held.
  assert.ok(texts.some((t) => /T-pose: get ready, \d s/.test(t)) && texts.some((t) => /T-pose: hold for \d s/.test(t)));
  // After the T-pose the model poses the avatar.
  await until(page, () => window.uip.avatar.poses > 0, null, { what: 'poses after the T-pose' });
  assert.deepEqual(errors, []);
  await context.close();
});
