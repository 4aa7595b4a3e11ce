// Demo mode, end to end: the demo stream (six simulated nodes wearing CMU 02_01, a
// test-split clip) goes through the worker's fusion core and the shipped pose model,
// and the avatar's joints follow the clip's ground truth (public/demo/*.truth.f32).
// Compared root-aligned, as the model's test metric is: positions relative to the pelvis,
// in a body frame made of the hips and the spine (the ground truth has positions only).
// UIP_WRITE_SCREENSHOTS=1 also writes docs/images/app-demo.png (the main screen).
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { test } from 'node:test';
import { until, useApp, watchErrors } from './support/browser.mjs';

const PUBLIC = new URL('../../public/', import.meta.url);
const demo = JSON.parse(readFileSync(new URL('demo/index.json', PUBLIC))).streams[0];
const truthBytes = readFileSync(new URL(`demo/${demo.truth.file}`, PUBLIC));
const truth = new Float32Array(truthBytes.buffer, truthBytes.byteOffset, truthBytes.byteLength / 4);
const [truthFrames, J] = demo.truth.shape;
/** Mean root-aligned position error of the shipped model on the test split, cm (docs/results/pose.json). */
const testError = JSON.parse(readFileSync(new URL('../../docs/results/pose.json', import.meta.url))).models.uip.pos_err_cm;

const app = useApp({ bluetooth: false });

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const unit = (a) => a.map((v) => v / Math.hypot(...a));

/** Joints (J × [x, y, z]) relative to the pelvis, in the frame of hips (x) and spine (y). */
function rootAligned(joints) {
  const x = unit(sub(joints[1], joints[2]));
  const z = unit(cross(x, sub(joints[3], joints[0])));
  const y = cross(z, x);
  return joints.map((p) => {
    const d = sub(p, joints[0]);
    return [dot(d, x), dot(d, y), dot(d, z)];
  });
}

const truthAt = (k) => Array.from({ length: J }, (_, j) => Array.from(truth.subarray((k * J + j) * 3, (k * J + j) * 3 + 3)));

test('demo: the avatar moves and follows the ground truth within the model test error', async () => {
  const page = await app.browser.newPage({ viewport: { width: 1280, height: 720 } });
  const errors = watchErrors(page);
  // The demo is the default source: opening the app starts it.
  const t0 = Date.now();
  await page.goto(app.server.url);
  await until(page, () => (window.uip?.avatar.poses ?? 0) > 10, null, { timeout: 30_000, what: 'poses on the avatar' });
  const firstPoseS = (Date.now() - t0) / 1000;
  assert.match(await page.getByTestId('pose-model').textContent(), /Pose model: uip/);
  assert.match(await page.getByTestId('calibration-auto').textContent(), /T-pose .*applied/);

  // Smooth: poses come in bursts of several frames, but nearly every drawn frame shows a
  // new one (showing only each burst's newest would change it on about one draw in four).
  // The render loop (in the avatar worker) counts its last second of draws. Counted over
  // seconds in which the pose stream flowed (the pose on show moved on by most of a
  // second): each pass of the demo starts with its still and T-pose window, which has no
  // pose to show, and where that falls depends on how fast the machine opened the app.
  const shares = [];
  let before = await page.evaluate(() => window.uip.avatar.drawnTimeS);
  for (let k = 0; shares.length < 4 && k < 40; k++) {
    await page.waitForTimeout(500);
    const s = await page.evaluate(() => ({ share: window.uip.avatar.newPoseShare, fps: window.uip.avatar.fps, drawnTimeS: window.uip.avatar.drawnTimeS }));
    if (k % 2 === 1) {
      if (s.drawnTimeS - before > 0.8) shares.push(s);
      before = s.drawnTimeS;
    }
  }
  assert.equal(shares.length, 4, 'four seconds of pose stream within 20 s');
  const changed = shares.reduce((a, s) => a + s.share, 0) / shares.length;
  console.log(`draws per second ${shares.map((s) => s.fps).join(', ')}; ${(100 * changed).toFixed(0)} % showed a new pose (mean of 4 one-second windows of pose stream)`);
  assert.ok(changed >= 0.7, `only ${(100 * changed).toFixed(0)} % of the drawn frames showed a new pose`);

  // Sample what the avatar shows with the time of its pose, over three passes of the clip
  // (one pass is 2.9 s; a sample costs a page round trip, slow on a loaded machine).
  const samples = [];
  const clipS = truthFrames / demo.truth.fps;
  let pass = 0;
  let lastT = -Infinity;
  while (pass < 3 && samples.length < 400) {
    const s = await page.evaluate(async (truthS) => {
      const { session, avatar } = window.uip;
      const { drawnTimeS, joints } = await avatar.sample();
      const originMs = performance.timeOrigin + performance.now() - session.nowMs();
      // Stream time of the pose on show, relative to the clip's first truth frame.
      const clipT = (drawnTimeS * 1000 + originMs - session.transport.hostTimeAt(truthS)) / 1000;
      return { clipT, joints };
    }, demo.truth.first_frame_stream_s);
    // The loop started over (the demo replays its stream): the next pass.
    if (s.clipT < lastT - 0.5) pass += 1;
    lastT = s.clipT;
    if (pass < 3 && s.clipT >= 0 && s.clipT < clipS) samples.push({ ...s, pass });
    await page.waitForTimeout(20);
  }
  assert.ok(samples.length >= 30, `only ${samples.length} samples inside the clip in three passes`);

  let sum = 0;
  let n = 0;
  const pelvisTrack = [];
  const truthTrack = [];
  const wristTrack = [];
  for (const { clipT, joints, pass } of samples) {
    const k = Math.round(clipT * demo.truth.fps);
    if (k < 0 || k >= truthFrames) continue;
    const a = rootAligned(joints);
    const b = rootAligned(truthAt(k));
    for (let j = 0; j < J; j++) sum += Math.hypot(...sub(a[j], b[j]));
    n += J;
    if (pass !== samples[0].pass) continue; // travel and swing: within one pass
    pelvisTrack.push(joints[0]);
    truthTrack.push(truthAt(k)[0]);
    wristTrack.push(a[20]);
  }
  const errCm = (100 * sum) / n;
  // The body walks: its pelvis travels with the truth's, and its arms swing.
  const horizontal = (a, b) => Math.hypot(a[0] - b[0], a[2] - b[2]);
  const travel = horizontal(pelvisTrack.at(-1), pelvisTrack[0]);
  const truthTravel = horizontal(truthTrack.at(-1), truthTrack[0]);
  const swing = Math.max(...wristTrack.map((p) => p[2])) - Math.min(...wristTrack.map((p) => p[2]));
  console.log(`first pose ${firstPoseS.toFixed(1)} s after opening the page; ${samples.length} samples; root-aligned joint error ${errCm.toFixed(1)} cm (model test error ${testError.toFixed(1)} cm); pelvis travel ${travel.toFixed(2)} m (truth ${truthTravel.toFixed(2)} m); left wrist swing ${(100 * swing).toFixed(0)} cm`);
  assert.ok(errCm <= 1.5 * testError, `avatar is ${errCm.toFixed(1)} cm from the truth, model test error ${testError.toFixed(1)} cm`);
  assert.ok(travel > 0.25 * truthTravel, `the pelvis moved ${travel.toFixed(2)} m, the truth ${truthTravel.toFixed(2)} m`);
  assert.ok(swing > 0.05, `the left wrist swung only ${(100 * swing).toFixed(0)} cm`);
  assert.deepEqual(errors, []);
  // UIP_WRITE_SCREENSHOTS=1: the main screen with the avatar walking (README, docs/web.md).
  if (process.env.UIP_WRITE_SCREENSHOTS === '1') {
    await page.screenshot({ path: fileURLToPath(new URL('../../docs/images/app-demo.png', import.meta.url)) });
  }
  await page.close();
});

test('orbit camera: the avatar worker takes the page\'s drag and wheel; follow off holds the view', async () => {
  const page = await app.browser.newPage({ viewport: { width: 1280, height: 720 } });
  const errors = watchErrors(page);
  await page.goto(app.server.url);
  await until(page, () => (window.uip?.avatar.poses ?? 0) > 10, null, { timeout: 30_000, what: 'poses on the avatar' });
  assert.equal(await page.evaluate(() => window.uip.avatar.offscreen), true, 'Chromium draws the avatar in its worker');
  const camera = async () => (await page.evaluate(() => window.uip.avatar.sample())).camera;
  await page.uncheck('#viewer-follow');
  await page.waitForTimeout(300);
  const c0 = await camera();
  await page.waitForTimeout(500);
  const still = await camera();
  assert.ok(Math.hypot(...sub(still, c0)) < 1e-6, `follow off, yet the camera moved ${Math.hypot(...sub(still, c0)).toFixed(3)} m`);
  // A horizontal drag turns the camera about the vertical axis: same height, new place.
  const box = await page.getByTestId('avatar-stage').boundingBox();
  const [x, y] = [box.x + box.width / 2, box.y + box.height / 2];
  await page.mouse.move(x, y);
  await page.mouse.down();
  for (let k = 1; k <= 10; k++) await page.mouse.move(x + 25 * k, y);
  await page.mouse.up();
  await page.waitForTimeout(200);
  const c1 = await camera();
  const moved = Math.hypot(c1[0] - c0[0], c1[2] - c0[2]);
  console.log(`drag 250 px: camera moved ${moved.toFixed(2)} m around the body, height ${c0[1].toFixed(2)} -> ${c1[1].toFixed(2)} m`);
  assert.ok(moved > 0.3, `a 250 px drag moved the camera only ${moved.toFixed(2)} m`);
  assert.ok(Math.abs(c1[1] - c0[1]) < 0.05, 'a horizontal drag changed the camera height');
  // The wheel zooms in: the camera comes closer to the orbit target (0.9 m above the ground).
  await page.mouse.wheel(0, -400);
  await page.waitForTimeout(200);
  const c2 = await camera();
  assert.ok(Math.abs(c2[1] - 0.9) < Math.abs(c1[1] - 0.9) - 0.02, `wheel: camera height ${c1[1].toFixed(2)} -> ${c2[1].toFixed(2)} m, not closer to the target`);
  assert.deepEqual(errors, []);
  await page.close();
});

test('without OffscreenCanvas the same render loop runs on the page', async () => {
  const context = await app.browser.newContext({ viewport: { width: 1280, height: 720 } });
  await context.addInitScript(() => delete HTMLCanvasElement.prototype.transferControlToOffscreen);
  const page = await context.newPage();
  const errors = watchErrors(page);
  await page.goto(app.server.url);
  await until(page, () => (window.uip?.avatar.poses ?? 0) > 10, null, { timeout: 30_000, what: 'poses on the avatar' });
  const s = await page.evaluate(async () => ({ offscreen: window.uip.avatar.offscreen, ...(await window.uip.avatar.sample()) }));
  assert.equal(s.offscreen, false);
  assert.equal(s.joints.length, 24);
  assert.ok(Number.isFinite(s.drawnTimeS), 'a pose on show');
  assert.deepEqual(errors, []);
  await context.close();
});
