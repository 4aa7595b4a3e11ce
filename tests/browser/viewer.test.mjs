// The avatar viewer (web/viewer.html): body.glb loads in three.js in headless Chromium
// with its 24 SMPL-named bones; the rest pose is the 1.75 m T-pose; at mocap frames the
// rendered bones sit on the exported forward-kinematics joints; the canvas is not blank.
// UIP_WRITE_SCREENSHOTS=1 writes docs/images/avatar-tpose.png and avatar-mocap.png.
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { test } from 'node:test';
import { fileURLToPath } from 'node:url';
import { useApp, watchErrors } from './support/browser.mjs';

const ROOT = new URL('../../', import.meta.url);
const CLIP = JSON.parse(readFileSync(new URL('public/viewer/cmu-02_01.json', ROOT), 'utf8'));
const WRITE = process.env.UIP_WRITE_SCREENSHOTS === '1';
const SMPL_JOINTS = [
  'pelvis', 'l_hip', 'r_hip', 'spine1', 'l_knee', 'r_knee', 'spine2', 'l_ankle', 'r_ankle', 'spine3', 'l_foot', 'r_foot',
  'neck', 'l_collar', 'r_collar', 'head', 'l_shoulder', 'r_shoulder', 'l_elbow', 'r_elbow', 'l_wrist', 'r_wrist', 'l_hand', 'r_hand',
];
const L_WRIST = SMPL_JOINTS.indexOf('l_wrist');
const R_WRIST = SMPL_JOINTS.indexOf('r_wrist');

const app = useApp({ bluetooth: false });

/** Opens viewer.html with `query`, waits for the viewer, returns {page, errors, close}. */
async function openViewer(query) {
  const context = await app.browser.newContext({ viewport: { width: 800, height: 600 } });
  const page = await context.newPage();
  const errors = watchErrors(page);
  await page.goto(`${app.server.url}viewer.html${query}`);
  await page.waitForFunction(() => window.__viewer, null, { timeout: 15_000 });
  await page.evaluate(() => window.__viewer.ready);
  return { page, errors, close: () => context.close() };
}

/** Mean and standard deviation of the canvas's luminance, 0–255 (the WebGL buffer is preserved). */
const canvasStats = (page) =>
  page.evaluate(() => {
    const src = document.querySelector('#stage canvas');
    const c = document.createElement('canvas');
    c.width = src.width;
    c.height = src.height;
    const g = c.getContext('2d');
    g.drawImage(src, 0, 0);
    const { data } = g.getImageData(0, 0, c.width, c.height);
    let sum = 0;
    let sq = 0;
    const n = data.length / 4;
    for (let i = 0; i < data.length; i += 4) {
      const y = 0.2126 * data[i] + 0.7152 * data[i + 1] + 0.0722 * data[i + 2];
      sum += y;
      sq += y * y;
    }
    const mean = sum / n;
    return { mean, sd: Math.sqrt(sq / n - mean * mean), width: c.width, height: c.height };
  });

const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);

test('T-pose: the GLB loads with its 24 SMPL bones, 1.75 m tall, arms spread', async () => {
  const { page, errors, close } = await openViewer('?tpose=1');
  try {
    assert.equal(await page.evaluate(() => window.__viewer.frame), -1);
    const names = await page.evaluate(() => window.__viewer.boneNames());
    assert.deepEqual([...names].sort(), [...SMPL_JOINTS].sort(), 'the skeleton has the 24 SMPL-named bones');
    const joints = await page.evaluate(() => window.__viewer.joints());
    const box = await page.evaluate(() => window.__viewer.meshBox());
    const height = box.max[1] - box.min[1];
    const span = box.max[0] - box.min[0]; // fingertip to fingertip along x
    const wrists = dist(joints[L_WRIST], joints[R_WRIST]);
    console.log(`T-pose: height ${height.toFixed(3)} m, arm span ${span.toFixed(3)} m, wrists ${wrists.toFixed(3)} m apart`);
    assert.ok(Math.abs(height - 1.75) < 0.02, `body height ${height} m`);
    assert.ok(span > 1.5 && span < 1.9, `arm span (mesh width) ${span} m`);
    // Wrist joints sit a hand's length inside the fingertips: ~0.75 of the height.
    assert.ok(wrists > 1.2 && wrists < 1.45, `wrists ${wrists} m apart`);
    // T-pose: wrists level with each other and with the shoulders, on the x axis.
    assert.ok(Math.abs(joints[L_WRIST][1] - joints[R_WRIST][1]) < 0.005);
    assert.ok(joints[L_WRIST][0] > 0.5 && joints[R_WRIST][0] < -0.5, 'left wrist at +x, right at -x');
    const stats = await canvasStats(page);
    console.log(`T-pose canvas ${stats.width}×${stats.height}: luminance mean ${stats.mean.toFixed(1)}, sd ${stats.sd.toFixed(1)}`);
    assert.ok(stats.sd > 8, `canvas is not blank (luminance sd ${stats.sd})`);
    if (WRITE) await page.screenshot({ path: fileURLToPath(new URL('docs/images/avatar-tpose.png', ROOT)) });
    assert.deepEqual(errors, []);
  } finally {
    await close();
  }
});

test('mocap frames: rendered bones match the exported FK joints within 2 cm', async () => {
  assert.ok(CLIP.checks.length >= 2, 'the export has check frames');
  let worst = 0;
  for (const check of CLIP.checks) {
    const { page, errors, close } = await openViewer(`?frame=${check.frame}`);
    try {
      assert.equal(await page.evaluate(() => window.__viewer.frame), check.frame);
      const joints = await page.evaluate(() => window.__viewer.joints());
      const errs = joints.map((p, j) => dist(p, check.joints_m[j]));
      const max = Math.max(...errs);
      worst = Math.max(worst, max);
      console.log(`frame ${check.frame}: max joint error ${(max * 1000).toFixed(2)} mm (${SMPL_JOINTS[errs.indexOf(max)]})`);
      assert.ok(max < 0.02, `frame ${check.frame}: ${SMPL_JOINTS[errs.indexOf(max)]} is ${max} m off`);
      // The sensor boxes and the 15 pair lines follow the clip.
      const lines = await page.evaluate(() => {
        const v = window.__viewer.viewer;
        return { frame: v.frame, pairs: v.clip.pairs.length, sensors: v.clip.frames[v.frame].sensors_m.length };
      });
      assert.deepEqual(lines, { frame: check.frame, pairs: 15, sensors: 6 });
      assert.deepEqual(errors, []);
    } finally {
      await close();
    }
  }
  console.log(`worst joint error over ${CLIP.checks.length} frames: ${(worst * 1000).toFixed(2)} mm`);
});

test('mocap frame: sensors and pair lines drawn, canvas not blank', async () => {
  // The frame nearest the middle with the most pairs in line of sight (green lines).
  const green = CLIP.frames.map((f) => f.occluded.filter((o) => o < CLIP.occluded_threshold).length);
  const mid = Math.floor(CLIP.frames.length / 2);
  const best = Math.max(...green);
  const frame = green.map((g, k) => [g, k]).filter(([g]) => g === best).sort((a, b) => Math.abs(a[1] - mid) - Math.abs(b[1] - mid))[0][1];
  const { page, errors, close } = await openViewer(`?frame=${frame}`);
  try {
    assert.equal(await page.evaluate(() => window.__viewer.frame), frame);
    const stats = await canvasStats(page);
    console.log(`frame ${frame} (${best} of 15 pairs in line of sight) canvas: luminance mean ${stats.mean.toFixed(1)}, sd ${stats.sd.toFixed(1)}`);
    assert.ok(stats.sd > 8, `canvas is not blank (luminance sd ${stats.sd})`);
    if (WRITE) await page.screenshot({ path: fileURLToPath(new URL('docs/images/avatar-mocap.png', ROOT)) });
    assert.deepEqual(errors, []);
  } finally {
    await close();
  }
});

test('playing advances the frame; the slider pins it', async () => {
  const { page, errors, close } = await openViewer('');
  try {
    const start = await page.evaluate(() => window.__viewer.frame);
    await page.waitForFunction((f) => window.__viewer.frame !== f, start, { timeout: 10_000 });
    await page.click('#play'); // pause
    await page.locator('#slider').fill('40');
    assert.equal(await page.evaluate(() => window.__viewer.frame), 40);
    assert.equal(await page.textContent('#play'), 'Play');
    assert.deepEqual(errors, []);
  } finally {
    await close();
  }
});
