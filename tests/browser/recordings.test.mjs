// Recordings in headless Chromium: a 30 s demo capture survives a reload mid-recording
// and is recovered whole (≤ 1 s lost); each export re-imports (BVH and GLB through the
// three.js loaders, the native file back into the app) with joint rotations equal within
// 0.1°; damaged files are refused with a message naming the problem and break nothing;
// ?session=<url> opens a recording read-only.
import assert from 'node:assert/strict';
import { copyFile, mkdir, rm, writeFile } from 'node:fs/promises';
import { join } from 'node:path';
import { before, test } from 'node:test';
import { fileURLToPath } from 'node:url';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { until, useApp, watchErrors } from './support/browser.mjs';
import { addPoseRecording, appPage, downloadOf, exportRow } from './support/recordings.mjs';
import { DIST } from './support/server.mjs';
import { readFileSync } from 'node:fs';

const FIXTURES = fileURLToPath(new URL('../fixtures/', import.meta.url));
const CACHE = fileURLToPath(new URL('../../.cache/browser-made/', import.meta.url));
/** Browser-made files for the Python suite: committed fixtures when asked to refresh them. */
const OUT = process.env.UIP_WRITE_FIXTURES ? FIXTURES : CACHE;

const clip = JSON.parse(readFileSync(new URL('../../public/viewer/cmu-02_01.json', import.meta.url), 'utf8'));

const app = useApp({ bluetooth: false });
before(async () => {
  await mkdir(OUT, { recursive: true });
});

/** Angle between two unit quaternions (any order of components, same for both), degrees. */
const angleDeg = (a, b) => {
  const dot = Math.abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]);
  return (2 * Math.acos(Math.min(1, dot)) * 180) / Math.PI;
};
const unit = (q) => {
  const n = Math.hypot(...q);
  return q.map((v) => v / n);
};

test('a 30 s demo recording survives a reload mid-recording and is recovered with ≤ 1 s lost', async (t) => {
  const { context, page } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const errors = watchErrors(page);
  await page.click('#source-demo');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'demo', null, { what: 'demo running' });
  await page.click('#rec-start');
  await until(page, () => Number(document.querySelector('[data-testid=rec-status]')?.dataset.duration) >= 30.5, null, {
    timeout: 60_000,
    what: '30 s recorded',
  });
  const storedBefore = await page.$eval('[data-testid=rec-status]', (e) => Number(e.dataset.duration));
  const wallBefore = Date.now();
  await page.reload();
  const notice = page.getByTestId('rec-recover');
  await notice.waitFor({ state: 'visible' });
  assert.match(await notice.textContent(), /interrupted/);
  await page.click('#rec-recover-yes');
  const row = page.locator('li[data-recovered="true"]');
  await row.waitFor();
  const recovered = Number(await row.getAttribute('data-duration'));
  assert.ok(recovered >= 29, `recovered ${recovered} s ≥ 29 s`);
  // What the page showed as stored just before the reload is all there.
  assert.ok(recovered >= storedBefore - 1, `recovered ${recovered} s, ${storedBefore} s stored ${Date.now() - wallBefore} ms before the reload`);
  assert.match(await row.textContent(), /recovered/);
  assert.equal(await notice.isHidden(), true);
  t.diagnostic(`recovered ${recovered.toFixed(2)} s; ${storedBefore.toFixed(2)} s were stored when the reload was asked for`);

  // The recovered session exports as a native file that opens again, frames and all.
  const id = await row.getAttribute('data-id');
  const file = await exportRow(page, id, 'uiprec');
  assert.match(file.name, /\.uiprec$/);
  await writeFile(join(CACHE, 'recovered-demo.uiprec'), file.bytes).catch(async () => {
    await mkdir(CACHE, { recursive: true });
    await writeFile(join(CACHE, 'recovered-demo.uiprec'), file.bytes);
  });
  const check = await page.evaluate(async ([id, bytes]) => {
    const { library } = globalThis.uip;
    const a = await library.load(id);
    const b = await library.open(new Uint8Array(bytes));
    return {
      notifications: [a.raw.lengths.length, b.raw.lengths.length],
      frames: [a.frames.length, b.frames.length],
      sameFrames: a.frames.every((v, i) => Object.is(v, b.frames[i])),
      recovered: b.manifest.recovered,
      duration: b.manifest.duration_s,
      restarts: b.manifest.restarts_us.length,
      layoutStride: b.manifest.frames.layout.stride,
    };
  }, [id, [...file.bytes]]);
  assert.equal(check.notifications[0], check.notifications[1]);
  // The demo stream sends about 52 gateway notifications a second.
  assert.ok(check.notifications[0] > 29 * 45, `notifications: ${check.notifications[0]}`);
  assert.equal(check.frames[0], check.frames[1]);
  assert.ok(check.sameFrames, 'frames identical after the round trip');
  assert.equal(check.recovered, true);
  assert.ok(check.restarts >= 3, `the looping demo restarted ${check.restarts} times in 30 s`);
  assert.deepEqual(errors, []);
  await context.close();
});

test('exports re-import: BVH and GLB through three.js loaders, the native file back into the app; .npz for numpy', async () => {
  const { context, page } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const errors = watchErrors(page);
  const id = await addPoseRecording(page);
  await page.locator(`li[data-id="${id}"]`).waitFor();
  const truth = clip.frames.map((f) => f.rot_wxyz.map((q) => unit(q)));
  const root = clip.frames.map((f) => f.root_m);

  // BVH → three.js BVHLoader: every joint's quaternion per frame, and the root position.
  const bvh = await exportRow(page, id, 'bvh');
  assert.match(bvh.name, /\.bvh$/);
  const parsed = new BVHLoader().parse(new TextDecoder().decode(bvh.bytes));
  assert.deepEqual(
    parsed.skeleton.bones.map((b) => b.name).filter((n) => clip.joints.includes(n)).sort(),
    [...clip.joints].sort(),
    'the 24 SMPL joints (plus an end site per leaf)',
  );
  let worstBvh = 0;
  for (const track of parsed.clip.tracks.filter((t) => t.name.endsWith('.quaternion'))) {
    const joint = clip.joints.indexOf(track.name.split('.')[0]);
    assert.ok(joint >= 0, track.name);
    assert.equal(track.values.length / 4, clip.frames.length);
    for (let f = 0; f < clip.frames.length; f++) {
      const [x, y, z, w] = track.values.slice(f * 4, f * 4 + 4);
      worstBvh = Math.max(worstBvh, angleDeg([w, x, y, z], truth[f][joint]));
    }
  }
  assert.ok(worstBvh < 0.1, `BVH joint rotations within 0.1° (worst ${worstBvh.toFixed(5)}°)`);
  const pelvisPos = parsed.clip.tracks.find((t) => t.name === 'pelvis.position');
  for (let f = 0; f < clip.frames.length; f++) {
    for (let k = 0; k < 3; k++) assert.ok(Math.abs(pelvisPos.values[f * 3 + k] - root[f][k]) < 1e-4, 'root position');
  }

  // GLB → three.js GLTFLoader: the avatar with one animation of the 24 bones.
  const glb = await exportRow(page, id, 'glb');
  assert.match(glb.name, /\.glb$/);
  const gltf = await new Promise((resolve, reject) =>
    new GLTFLoader().parse(glb.bytes.buffer.slice(glb.bytes.byteOffset, glb.bytes.byteOffset + glb.bytes.byteLength), '', resolve, reject),
  );
  let skinned = 0;
  gltf.scene.traverse((o) => (skinned += o.isSkinnedMesh ? 1 : 0));
  assert.equal(skinned, 1, 'the avatar mesh is in the file');
  assert.equal(gltf.animations.length, 1);
  let worstGlb = 0;
  let tracks = 0;
  for (const track of gltf.animations[0].tracks.filter((t) => t.name.endsWith('.quaternion'))) {
    const joint = clip.joints.indexOf(track.name.split('.')[0]);
    assert.ok(joint >= 0, track.name);
    tracks++;
    for (let f = 0; f < clip.frames.length; f++) {
      const [x, y, z, w] = track.values.slice(f * 4, f * 4 + 4);
      worstGlb = Math.max(worstGlb, angleDeg([w, x, y, z], truth[f][joint]));
    }
  }
  assert.equal(tracks, 24);
  assert.ok(worstGlb < 0.1, `GLB joint rotations within 0.1° (worst ${worstGlb.toFixed(5)}°)`);

  // .npz and the native file: kept for the Python suite (tests/python/test_recording.py).
  const npz = await exportRow(page, id, 'npz');
  assert.match(npz.name, /\.npz$/);
  const native = await exportRow(page, id, 'uiprec');
  await writeFile(join(OUT, 'browser-made.npz'), npz.bytes);
  await writeFile(join(OUT, 'browser-made.uiprec'), native.bytes);

  // CSVs: a header and one row per frame / notification.
  const csv = new TextDecoder().decode((await exportRow(page, id, 'csv')).bytes).trim().split('\n');
  assert.equal(csv.length, clip.frames.length + 1);
  assert.match(csv[0], /^time_s,pose_local_wxyz\[0\],/);
  const packets = new TextDecoder().decode((await exportRow(page, id, 'packets-csv')).bytes).trim().split('\n');
  assert.equal(packets[0], 'time_s,link,length,bytes_hex');
  assert.match(packets[1], /^\d+\.\d{6},\d+,\d+,55[0-9a-f]+$/);

  // The native file back into the app through the file picker: a second session, equal.
  await page.setInputFiles('#rec-import-file', { name: native.name, mimeType: 'application/zip', buffer: Buffer.from(native.bytes) });
  await until(page, () => document.querySelectorAll('[data-testid=rec-list] li[data-id]').length === 2, null, { what: 'imported session listed' });
  const same = await page.evaluate(async (firstId) => {
    const { library } = globalThis.uip;
    const ids = (await library.store.list()).map((s) => s.id);
    const other = ids.find((i) => i !== firstId);
    const [a, b] = [await library.load(firstId), await library.load(other)];
    let worst = 0;
    for (let i = 0; i < a.frames.length; i++) worst = Math.max(worst, Math.abs(a.frames[i] - b.frames[i]));
    return { n: [a.frames.length, b.frames.length], worst, raw: [a.raw.bytes.length, b.raw.bytes.length], name: b.manifest.name };
  }, id);
  assert.equal(same.n[0], same.n[1]);
  assert.equal(same.worst, 0);
  assert.equal(same.raw[0], same.raw[1]);
  assert.equal(same.name, 'cmu walk with pose');
  // "Open recording…" of the source panel replays a .uiprec's raw packets live.
  await page.setInputFiles('.source input[type=file]', { name: native.name, mimeType: 'application/zip', buffer: Buffer.from(native.bytes) });
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'replay', null, { what: 'replaying the .uiprec' });
  await until(page, () => Number(document.querySelector('tr[data-node=head] [data-col=packets]')?.dataset.value) > 20, null, { what: 'replayed packets' });
  assert.deepEqual(errors, []);
  await context.close();
});

test('truncated and bit-flipped recordings are refused with a message naming the problem; the library is unharmed', async () => {
  const { context, page } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const errors = watchErrors(page);
  const id = await addPoseRecording(page, 'good one');
  await page.locator(`li[data-id="${id}"]`).waitFor();
  const native = (await exportRow(page, id, 'uiprec')).bytes;

  const tryImport = async (name, bytes) => {
    await page.setInputFiles('#rec-import-file', { name, mimeType: 'application/zip', buffer: Buffer.from(bytes) });
    await until(page, (n) => document.querySelector('[data-testid=rec-error]')?.textContent.includes(n), name, { what: `error for ${name}` });
    return page.$eval('[data-testid=rec-error]', (e) => e.textContent);
  };
  const cut = native.slice(0, Math.floor(native.length * 0.6));
  assert.match(await tryImport('cut.uiprec', cut), /cut\.uiprec was not imported: recording file: the zip (container is damaged or cut short|directory is missing)/);
  // A flipped bit inside each entry's data: the zip checksum catches it and names the entry.
  const { entries } = zipEntries(native);
  for (const e of entries) {
    const flipped = native.slice();
    flipped[e.dataStart + Math.floor(e.compressedSize / 2)] ^= 0x10;
    const text = await tryImport(`flip-${e.name}.uiprec`, flipped);
    assert.match(text, new RegExp(`flip-${e.name.replace('.', '\\.')}\\.uiprec was not imported: .*(${e.name.replace('.', '\\.')}|zip container)`), text);
  }
  assert.match(await tryImport('notazip.uiprec', new TextEncoder().encode('hello, not a recording')), /not a recording/);
  // Nothing was added, and the good session still loads and exports.
  const ids = await page.$$eval('[data-testid=rec-list] li[data-id]', (els) => els.map((e) => e.dataset.id));
  assert.deepEqual(ids, [id]);
  const again = (await exportRow(page, id, 'uiprec')).bytes;
  assert.equal(again.length, native.length);
  assert.deepEqual(errors, []);
  await context.close();
});

test('?session=<url> opens a recording read-only', async () => {
  const { context, page } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const id = await addPoseRecording(page, 'shared walk');
  await page.locator(`li[data-id="${id}"]`).waitFor();
  const native = (await exportRow(page, id, 'uiprec')).bytes;
  await context.close();
  await writeFile(join(DIST, 'shared-walk.uiprec'), native);
  try {
    const { context: fresh, page: viewer } = await appPage(app.browser, `${app.server.url}?session=${encodeURIComponent('shared-walk.uiprec')}`);
    const errors = watchErrors(viewer);
    const row = viewer.locator('li[data-id="read-only"]');
    await row.waitFor();
    assert.match(await row.textContent(), /shared walk.*read-only/);
    assert.equal(await row.locator('button.rec-delete').count(), 0, 'a read-only recording cannot be deleted');
    assert.equal((await viewer.evaluate(() => globalThis.uip.library.store.list())).length, 0, 'nothing stored');
    // It replays: play, pause, seek.
    await row.locator('button.rec-replay').click();
    await until(viewer, () => Number(document.querySelector('[data-testid=rec-player]')?.dataset.position) > 0.3, null, { what: 'replay advances' });
    await viewer.click('.rec-play');
    const paused = Number(await viewer.getAttribute('[data-testid=rec-player]', 'data-position'));
    await viewer.waitForTimeout(300);
    assert.equal(Number(await viewer.getAttribute('[data-testid=rec-player]', 'data-position')), paused, 'paused');
    await viewer.locator('.rec-seek').fill('2');
    await until(viewer, () => Math.abs(Number(document.querySelector('[data-testid=rec-player]')?.dataset.position) - 2) < 0.05, null, { what: 'seek' });
    // A URL that is not there says so.
    await viewer.goto(`${app.server.url}?session=missing.uiprec`);
    await until(viewer, () => /missing\.uiprec: HTTP 404/.test(document.querySelector('[data-testid=rec-error]')?.textContent ?? ''), null, { what: '404 message' });
    // The browser logs the 404 itself; nothing else went wrong.
    assert.deepEqual(errors.filter((e) => !/status of 404/.test(e)), []);
    await fresh.close();
  } finally {
    await rm(join(DIST, 'shared-walk.uiprec'), { force: true });
  }
});

/** Local file headers of a zip: name, where its data starts, its compressed size. */
function zipEntries(zip) {
  const view = new DataView(zip.buffer, zip.byteOffset, zip.byteLength);
  const entries = [];
  let at = 0;
  while (at + 30 <= zip.length && view.getUint32(at, true) === 0x04034b50) {
    const compressedSize = view.getUint32(at + 18, true);
    const nameLength = view.getUint16(at + 26, true);
    const extra = view.getUint16(at + 28, true);
    const name = new TextDecoder().decode(zip.subarray(at + 30, at + 30 + nameLength));
    const dataStart = at + 30 + nameLength + extra;
    entries.push({ name, dataStart, compressedSize });
    at = dataStart + compressedSize;
  }
  return { entries };
}

test('a demo recording re-processes through a fresh core and is compared with what was recorded', async () => {
  const { context, page } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const errors = watchErrors(page);
  await page.click('#source-demo');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'demo', null, { what: 'demo running' });
  await page.click('#rec-start');
  // Longer than one loop of the 6.8 s demo: re-processing restarts the core where the capture did.
  await until(page, () => Number(document.querySelector('[data-testid=rec-status]')?.dataset.duration) >= 9, null, { timeout: 30_000, what: '9 s recorded' });
  await page.click('#rec-stop');
  const row = page.locator('[data-testid=rec-list] li[data-id]').first();
  await row.waitFor();
  await row.locator('button.rec-reprocess').click();
  await until(page, () => document.querySelector('[data-testid=rec-compare]')?.dataset.state === 'done', null, { timeout: 30_000, what: 're-processed' });
  const compare = await page.$eval('[data-testid=rec-compare]', (e) => ({
    frames: Number(e.dataset.frames),
    speed: Number(e.dataset.speed),
    text: e.textContent,
    rows: Object.fromEntries([...e.querySelectorAll('tr[data-quantity]')].map((r) => [r.dataset.quantity, Number(r.children[3].textContent)])),
  }));
  // The recording against two fresh re-processings (also the determinism check below).
  const { recordedInSpan, spanS, timeline, deterministic } = await page.evaluate(async (id) => {
    const rec = await globalThis.uip.library.load(id);
    const [a, b] = [await globalThis.uip.reprocess(rec), await globalThis.uip.reprocess(rec)];
    const timesOf = (frames, layout) => {
      const o = typeof layout.time_s === 'number' ? layout.time_s : layout.time_s[0];
      return Array.from({ length: frames.length / layout.stride }, (_, i) => frames[i * layout.stride + o]);
    };
    // Where a frame stream starts, ends and jumps (for a failure's message).
    const span = (t) => {
      const jumps = t.flatMap((v, i) => (i > 0 && (v - t[i - 1] > 0.03 || v <= t[i - 1]) ? [`${t[i - 1].toFixed(3)}->${v.toFixed(3)}`] : []));
      return `${t.length} frames ${t[0]?.toFixed(3)}..${t.at(-1)?.toFixed(3)} s, jumps [${jumps.join(' ')}]`;
    };
    const m = rec.manifest;
    const recorded = timesOf(rec.frames, m.frames.layout);
    const [first, last] = [rec.raw.timesUs[0] / 1e6, rec.raw.timesUs.at(-1) / 1e6];
    // Recorded frames on the recording's clock, within the packets' span.
    const inSpan = recorded.filter((t) => t - m.session_offset_ms / 1000 >= first - 0.05 && t - m.session_offset_ms / 1000 <= last + 0.05).length;
    return {
      recordedInSpan: inSpan,
      spanS: last - first,
      timeline: `packets ${rec.raw.timesUs[0]}..${rec.raw.timesUs.at(-1)} us, restarts [${m.restarts_us}] us, calibrations [${m.calibration.map((c) => `${c.step} ${c.start_ms.toFixed(0)}-${c.end_ms.toFixed(0)}`)}] ms; recorded: ${span(recorded)}; re-processed: ${span(timesOf(a.frames, a.layout))}`,
      deterministic: a.frames.length === b.frames.length && a.frames.every((v, i) => Object.is(v, b.frames[i])),
    };
  }, await row.getAttribute('data-id'));
  // Re-processing covers the recorded packets, at 60 Hz. The live run may have more frames:
  // when the page is starved (a loaded machine), the demo's replay falls behind the wall
  // clock (it stamps each packet with its due time), and the live core, polled on the wall
  // clock, emits frames past max_wait without new data; so the live frames are compared
  // over the packets' span only.
  const expected = 60 * spanS;
  assert.ok(Math.abs(compare.frames - expected) <= 0.05 * expected + 10, `re-processed ${compare.frames} frames for ${spanS.toFixed(2)} s of packets: ${timeline}`);
  assert.ok(Math.abs(compare.frames - recordedInSpan) <= 0.05 * recordedInSpan + 10, `re-processed ${compare.frames} frames, recorded ${recordedInSpan} over the packets' span: ${timeline}`);
  // Faster than real time (the speed target is the recordings bench's, on a 10-minute
  // recording; this 9 s one is dominated by opening the core and the model).
  assert.ok(compare.speed > 1, `re-processing ran at ${compare.speed}× real time`);
  for (const q of ['ori_world_wxyz', 'acc_world_mps2', 'raw_distance_m', 'distance_m']) assert.ok(q in compare.rows, `${q} compared`);
  // Same packets, same core, but not the same state: the live core had been running
  // before the recording started (its node-clock mapping settled), the fresh one starts
  // from the first recorded packet, so frame times differ by a few tens of ms at first.
  assert.ok(compare.rows.raw_distance_m < 0.25, `raw distances RMS Δ ${compare.rows.raw_distance_m} m`);
  // Re-processing itself is deterministic: twice through fresh cores, the same frames.
  assert.ok(deterministic, 're-processing twice gives identical frames');
  if (process.env.UIP_WRITE_SCREENSHOTS === '1') {
    // README's screenshot: the library with a recording replaying and its re-processing.
    await row.locator('button.rec-replay').click();
    await page.waitForTimeout(1500);
    await page.screenshot({ path: fileURLToPath(new URL('../../docs/images/recordings.png', import.meta.url)), fullPage: true });
  }
  assert.deepEqual(errors, []);
  await context.close();
});

test('storage running low is warned about while recording; drag and drop imports; share falls back to a download', async () => {
  const { context, page } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const errors = watchErrors(page);
  // The browser's real estimate of what is left, against a threshold just above it (a
  // test profile has gigabytes free, and Chromium's quota override does not reach
  // navigator.storage.estimate): the recorder must warn within one check.
  const left = await page.evaluate(async () => {
    const e = await navigator.storage.estimate();
    return e.quota - e.usage;
  });
  await page.evaluate((bytes) => globalThis.uip.recorder.configure({ warnBelowBytes: bytes, quotaEveryMs: 1000 }), left + 50e6);
  await page.click('#source-demo');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'demo', null, { what: 'demo running' });
  await page.click('#rec-start');
  const warning = page.getByTestId('rec-warning');
  await warning.waitFor({ state: 'visible', timeout: 15_000 });
  assert.match(await warning.textContent(), /storage is running out: about \d+ min of recording left \(\d+ MB\)/);
  await page.click('#rec-stop');
  await page.locator('[data-testid=rec-list] li[data-id]').first().waitFor();

  // Share: headless Chromium on Linux cannot share files, so the .uiprec downloads.
  const row = page.locator('[data-testid=rec-list] li[data-id]').first();
  const shared = await downloadOf(page, () => row.locator('button.rec-share').click());
  assert.match(shared.name, /\.uiprec$/);

  // Drag and drop of that file onto the panel imports it as a second session.
  await page.evaluate((bytes) => {
    const data = new DataTransfer();
    data.items.add(new File([new Uint8Array(bytes)], 'dropped.uiprec', { type: 'application/zip' }));
    const panel = document.querySelector('[data-testid=recordings]');
    panel.dispatchEvent(new DragEvent('dragover', { dataTransfer: data, bubbles: true, cancelable: true }));
    panel.dispatchEvent(new DragEvent('drop', { dataTransfer: data, bubbles: true, cancelable: true }));
  }, [...shared.bytes]);
  await until(page, () => document.querySelectorAll('[data-testid=rec-list] li[data-id]').length === 2, null, { what: 'dropped file imported' });

  // Rename and delete.
  page.once('dialog', (d) => d.accept('outdoor walk'));
  await row.locator('button.rec-rename').click();
  await until(page, () => [...document.querySelectorAll('[data-testid=rec-name]')].some((e) => e.textContent === 'outdoor walk'), null, { what: 'renamed' });
  page.once('dialog', (d) => d.accept());
  await page.locator('li[data-id]', { hasText: 'outdoor walk' }).locator('button.rec-delete').click();
  await until(page, () => document.querySelectorAll('[data-testid=rec-list] li[data-id]').length === 1, null, { what: 'deleted' });
  assert.deepEqual(errors, []);
  await context.close();
});
