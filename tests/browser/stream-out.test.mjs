// Stream out, end to end: `uip relay` (the release binary), the demo in Chromium with
// Stream out on (VMC and VRChat), and an independent receiver (python-osc,
// tests/support/osc_receiver.py). Checks, over 30 s of streaming:
// - every VMC bone rotation equals the app's pose frame of the same time (/VMC/Ext/T)
//   within 1e-4 after the documented frame change (Unity: x mirrored, q -> (x, -y, -z, w));
// - the VRChat tracker positions match the avatar's joints on show within 1 mm;
// - the frame rate the receiver sees over 30 s is within 5 % of the model's (the pose
//   frames the app made in the same 30 s), also within runs of consecutive frames;
// that a recording's replay streams too; then that killing the receiver, and then the
// relay, leaves capture running and the panel saying so.
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { existsSync, readFileSync } from 'node:fs';
import { createInterface } from 'node:readline';
import { fileURLToPath } from 'node:url';
import { test } from 'node:test';
import { until, useApp, watchErrors } from './support/browser.mjs';
import { addPoseRecording } from './support/recordings.mjs';

const ROOT = fileURLToPath(new URL('../../', import.meta.url));
const UIP = process.env.UIP_BIN ?? `${ROOT}core-rs/target/release/uip`;
const PYTHON = `${ROOT}.venv/bin/python`;
const MODEL_HZ = 60;
const MEASURE_S = 30;

/** VMC bone name -> SMPL joint index (docs/stream.md). */
const BONES = {
  Hips: 0, LeftUpperLeg: 1, RightUpperLeg: 2, Spine: 3, LeftLowerLeg: 4, RightLowerLeg: 5, Chest: 6, LeftFoot: 7, RightFoot: 8,
  UpperChest: 9, LeftToes: 10, RightToes: 11, Neck: 12, LeftShoulder: 13, RightShoulder: 14, Head: 15, LeftUpperArm: 16,
  RightUpperArm: 17, LeftLowerArm: 18, RightLowerArm: 19, LeftHand: 20, RightHand: 21,
};
/** VRChat tracker -> SMPL joint index (docs/stream.md). */
const TRACKERS = { 1: 0, 2: 9, 3: 7, 4: 8, 5: 4, 6: 5, 7: 18, 8: 19, head: 15 };

/** Starts `cmd`; resolves once a stdout line matches `ready`, with every later line in `lines`. */
function start(cmd, args, ready) {
  const child = spawn(cmd, args, { stdio: ['pipe', 'pipe', 'inherit'] });
  const lines = [];
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`${cmd}: not ready in 20 s`)), 20_000);
    child.on('error', reject);
    child.on('exit', (code) => reject(new Error(`${cmd} exited (${code}) before it was ready`)));
    createInterface({ input: child.stdout }).on('line', (line) => {
      const m = line.match(ready);
      if (m && !child.readyMatch) {
        child.readyMatch = m;
        clearTimeout(timer);
        resolve({ child, match: m, lines });
      } else lines.push(line);
    });
  });
}

const app = useApp({ bluetooth: false });

test('stream out: uip relay -> python-osc gets the app pose as VMC and VRChat OSC; receiver and relay can die', { timeout: 180_000 }, async (t) => {
  assert.ok(existsSync(UIP), `no ${UIP}: build it with \`cargo build --release -p uip-cli\` (npm test does)`);
  const receiver = await start(PYTHON, ['tests/support/osc_receiver.py', '0', '0'], /^ready (\d+) (\d+)$/);
  const [vmcPort, vrchatPort] = [receiver.match[1], receiver.match[2]];
  const origin = new URL(app.server.url).origin;
  const relay = await start(UIP, ['relay', '--listen', '127.0.0.1:0', '--origin', origin, '--vmc-target', `127.0.0.1:${vmcPort}`, '--vrchat-target', `127.0.0.1:${vrchatPort}`], /^uip relay: listening on (ws:\S+)$/);
  t.after(() => {
    receiver.child.kill('SIGKILL');
    relay.child.kill('SIGKILL');
  });
  const received = () => receiver.lines.map((l) => JSON.parse(l));

  const page = await app.browser.newPage({ viewport: { width: 1280, height: 900 } });
  const errors = watchErrors(page);
  await page.goto(app.server.url); // the demo starts by itself
  await until(page, () => (window.uip?.avatar.poses ?? 0) > 5, null, { timeout: 60_000, what: 'demo poses' });
  // Every pose frame the app produces, by time, with when it came (epoch ms).
  await page.evaluate(() => {
    window.__frames = new Map();
    window.uip.session.frames.on((e) => {
      const { layout } = e;
      const at = Date.now();
      const time = typeof layout.time_s === 'number' ? layout.time_s : layout.time_s[0];
      for (let k = 0; k < e.count; k++) {
        const b = k * layout.stride;
        const [ro, rn] = layout.pose_local_wxyz;
        const [po, pn] = layout.root_pos_m;
        const pose = Array.from(e.frames.subarray(b + ro, b + ro + rn));
        if (!Number.isFinite(pose[0])) continue;
        // The world pelvis: the model's root_pos_m plus its pelvis rest (as the avatar shows it).
        const root = Array.from(e.frames.subarray(b + po, b + po + pn), (v, c) => v + (e.pelvisRestM?.[c] ?? 0));
        window.__frames.set(e.frames[b + time], { at, pose, root });
      }
    });
  });
  await page.fill('#stream-url', relay.match[1]);
  await page.check('#stream-vmc');
  await page.check('#stream-vrchat');
  await page.check('#stream-vrchat-head');
  await page.click('#stream-toggle');
  await until(page, () => document.querySelector('[data-testid=stream-state]')?.dataset.state === 'connected', null, { what: 'relay connected' });
  const deadline = Date.now() + 20_000;
  while (!received().some((m) => m.proto === 'vmc') || !received().some((m) => m.proto === 'vrchat')) {
    assert.ok(Date.now() < deadline, 'no OSC from the relay in 20 s');
    await page.waitForTimeout(200);
  }

  // 30 s of streaming; the avatar's joints sampled along the way.
  const t0 = Date.now() / 1000;
  const samples = [];
  while (Date.now() / 1000 < t0 + MEASURE_S) {
    samples.push(await page.evaluate(() => window.uip.avatar.sample()));
    await page.waitForTimeout(1000);
  }
  const t1 = Date.now() / 1000;
  await page.waitForTimeout(500); // the last frames of the window reach the receiver
  const all = received();
  const vmc = all.filter((m) => m.proto === 'vmc' && m.at >= t0 && m.at < t1);
  const vrchat = all.filter((m) => m.proto === 'vrchat');
  const frames = new Map(await page.evaluate(() => [...window.__frames]));
  const panelRate = Number(await page.getByTestId('stream-figures').getAttribute('data-rate'));
  const panelDropped = Number(await page.getByTestId('stream-figures').getAttribute('data-dropped'));

  // Rate over the 30 s: the receiver's frames against the model's (the pose frames the
  // app made in the same window). For information, also the rate within each run of
  // consecutive frames (a demo pass carries poses for about 4 of its 6.8 s: the stand-still
  // and T-pose at its start have none) by receive time, next to the app's own.
  const appFrames = [...frames.entries()].filter(([, f]) => f.at / 1000 >= t0 && f.at / 1000 < t1).sort((x, y) => x[0] - y[0]);
  const runRate = (items) => {
    let n = 0;
    let span = 0;
    let run = [items[0]];
    for (const m of [...items.slice(1), undefined]) {
      const last = run.at(-1);
      if (m && m.t > last.t && m.t - last.t < 0.1) {
        run.push(m);
        continue;
      }
      if (run.length > 10) {
        n += run.length - 1;
        span += run.at(-1).at - run[0].at;
      }
      run = m ? [m] : [];
    }
    return { rate: n / span, span };
  };
  const received30 = runRate(vmc);
  const made30 = runRate(appFrames.map(([t, f]) => ({ t, at: f.at / 1000 })));
  const ratio = vmc.length / appFrames.length;
  console.log(
    `over ${MEASURE_S} s: ${vmc.length} VMC bundles received, ${appFrames.length} pose frames made by the model: receiver rate = ${(100 * ratio).toFixed(1)} % of the model rate; ` +
      `within runs (${received30.span.toFixed(1)} s): receiver ${received30.rate.toFixed(2)} frames/s, model ${made30.rate.toFixed(2)} frames/s (nominal ${MODEL_HZ} Hz); the panel showed ${panelRate} frames/s and ${panelDropped} dropped since streaming started`,
  );
  assert.ok(Math.abs(ratio - 1) <= 0.05, `the receiver's rate is ${(100 * ratio).toFixed(1)} % of the model's over ${MEASURE_S} s`);
  assert.ok(Math.abs(received30.rate / made30.rate - 1) <= 0.05, `within runs the receiver got ${received30.rate.toFixed(2)} frames/s, the model made ${made30.rate.toFixed(2)}`);

  // VMC: every bone of every received frame against the app's frame of that time.
  let worstRot = 0;
  let worstHips = 0;
  let compared = 0;
  for (const m of vmc) {
    const f = frames.get(m.t);
    assert.ok(f, `no app frame at t = ${m.t}`);
    assert.equal(m.ok, 1);
    assert.deepEqual(m.root, [0, 0, 0, 0, 0, 0, 1]);
    assert.equal(Object.keys(m.bones).length, 22);
    for (const [name, j] of Object.entries(BONES)) {
      const [w, x, y, z] = f.pose.slice(4 * j, 4 * j + 4);
      const want = [x, -y, -z, w];
      const got = m.bones[name].slice(3);
      for (let k = 0; k < 4; k++) worstRot = Math.max(worstRot, Math.abs(got[k] - want[k]));
    }
    const hips = m.bones.Hips.slice(0, 3);
    worstHips = Math.max(worstHips, Math.abs(hips[0] + f.root[0]), Math.abs(hips[1] - f.root[1]), Math.abs(hips[2] - f.root[2]));
    compared += 1;
  }
  console.log(`VMC: ${compared} frames x 22 bones; largest rotation difference ${worstRot.toExponential(2)}, hips position ${worstHips.toExponential(2)} m`);
  assert.ok(worstRot <= 1e-4, `a VMC bone rotation is ${worstRot} from the app's pose frame`);
  assert.ok(worstHips <= 1e-6);

  // VRChat: the bundle of a frame is the one whose hip tracker sits where that frame's
  // VMC Hips does (both are the pelvis, scale 1 at the default 1.75 m height).
  const byHip = new Map(vrchat.map((m) => [JSON.stringify(m.trackers['1'].position), m]));
  const vmcByTime = new Map(all.filter((m) => m.proto === 'vmc').map((m) => [m.t, m]));
  let worstMm = 0;
  let matched = 0;
  for (const s of samples) {
    const v = vmcByTime.get(s.drawnTimeS);
    if (!v) continue; // a pose drawn before streaming started, or in a dropped frame
    const r = byHip.get(JSON.stringify(v.bones.Hips.slice(0, 3)));
    assert.ok(r, `no VRChat bundle for t = ${s.drawnTimeS}`);
    assert.equal(Object.keys(r.trackers).length, 9);
    for (const [tracker, j] of Object.entries(TRACKERS)) {
      const [x, y, z] = s.joints[j];
      const got = r.trackers[tracker].position;
      worstMm = Math.max(worstMm, 1000 * Math.hypot(got[0] + x, got[1] - y, got[2] - z));
      assert.equal(r.trackers[tracker].rotation.length, 3);
    }
    matched += 1;
  }
  console.log(`VRChat: ${matched} of ${samples.length} avatar samples matched; largest tracker distance from the avatar's joint ${worstMm.toFixed(3)} mm`);
  assert.ok(matched >= samples.length / 3, `only ${matched} of ${samples.length} avatar samples had their frame streamed`);
  assert.ok(worstMm <= 1, `a VRChat tracker is ${worstMm.toFixed(3)} mm from the avatar's joint`);

  // A recording's replay streams too: the library's CMU walk (30 fps, pose frames on a
  // layout of its own) played with the live source stopped.
  await page.click('#source-stop');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === '', null, { what: 'demo stopped' });
  const clip = JSON.parse(readFileSync(new URL('../../public/viewer/cmu-02_01.json', import.meta.url)));
  const id = await addPoseRecording(page);
  // The demo's last frames still in the relay's jitter buffer arrive first: wait until a
  // second passes with none.
  for (let last = -1, k = 0; receiver.lines.length !== last && k < 10; k++) {
    last = receiver.lines.length;
    await page.waitForTimeout(1000);
  }
  const before = receiver.lines.length;
  await page.locator(`li[data-id="${id}"] button.rec-replay`).click();
  const replayed = () => received().slice(before).filter((m) => m.proto === 'vmc');
  const replayDeadline = Date.now() + 20_000;
  while (replayed().length < 30) {
    assert.ok(Date.now() < replayDeadline, `only ${replayed().length} VMC frames from the replay in 20 s`);
    await page.waitForTimeout(200);
  }
  let worstReplay = 0;
  for (const m of replayed()) {
    const k = Math.round(m.t * clip.fps);
    assert.ok(Math.abs(m.t - k / clip.fps) < 1e-4, `replayed frame time ${m.t} is not a clip frame`);
    const f = clip.frames[k];
    for (const [name, j] of Object.entries(BONES)) {
      const [w, x, y, z] = f.rot_wxyz[j];
      const got = m.bones[name].slice(3);
      [x, -y, -z, w].forEach((v, i) => (worstReplay = Math.max(worstReplay, Math.abs(got[i] - v))));
    }
  }
  console.log(`replay: ${replayed().length} VMC frames of the recording; largest rotation difference from the clip ${worstReplay.toExponential(2)}`);
  assert.ok(worstReplay <= 1e-4);
  await page.click('#source-demo');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'demo', null, { what: 'demo running again' });
  await until(page, () => (window.uip?.avatar.poses ?? 0) > 5, null, { timeout: 30_000, what: 'demo poses again' });

  // The receiver dies: capture goes on, the panel says nobody is listening.
  receiver.child.kill('SIGKILL');
  await until(page, () => document.querySelectorAll('[data-testid=stream-outputs] li[data-receiver=refused]').length === 2, null, { what: 'panel: no receiver' });
  console.log(`receiver killed: ${await page.getByTestId('stream-outputs').textContent()}`);
  // The relay dies: capture goes on, the panel says the relay is gone and retries.
  relay.child.kill('SIGKILL');
  await until(page, () => document.querySelector('[data-testid=stream-state]')?.dataset.state === 'reconnecting', null, { what: 'panel: relay gone' });
  console.log(`relay killed: ${await page.getByTestId('stream-state').textContent()}`);
  // Counted from here: the avatar's count restarts with each source, and the replay's
  // last poses may still be counted until the demo's first arrive, so the demo may still
  // be in its calibration prefix: waited for (up to 15 s), not timed.
  const posesBefore = await page.evaluate(() => window.uip.avatar.poses);
  await until(page, (b) => window.uip.avatar.poses > b + 30, posesBefore, { what: `capture to go on (from ${posesBefore} poses)` });
  // The browser's own console line for the refused reconnection is expected.
  assert.deepEqual(errors.filter((e) => !/WebSocket connection to 'ws:\/\/127\.0\.0\.1:\d+\/' failed/.test(e)), []);
  await page.close();
});
