// Browser bench of the live path (issue "Live capture"): the built app in headless
// Chromium at 1280×720 opens with the demo (six nodes, 100 Hz IMU, 25 Hz UWB rounds,
// through the gateway link model); the bench times the first pose on the avatar, then,
// for `seconds` after a warm-up, reads the app's own meters: packet -> pose latency (a
// notification reaching the session to its step's poses back on the page) and its parts
// (to the worker, the step there, back to the page), worker time per frame, model frames
// missing, and the avatar's render-loop rate; then the latency again with the avatar not
// drawn.
// Prints one JSON line. `--write` also puts the figures into docs/results/performance.md.
import { readFileSync, writeFileSync } from 'node:fs';
import { cpus, loadavg } from 'node:os';
import { launch } from '../browser/support/browser.mjs';
import { serveDist } from '../browser/support/server.mjs';

const seconds = Number(process.argv.find((a) => /^\d+$/.test(a)) ?? 20);
const server = await serveDist();
const browser = await launch({ bluetooth: false });
const page = await (await browser.newContext({ viewport: { width: 1280, height: 720 } })).newPage();
// The demo starts on opening: the time to its first pose on the avatar (the stream's
// still and T-pose window, 2.7 s, comes first).
const openedAt = Date.now();
await page.goto(server.url);
await page.waitForFunction(() => (window.uip?.avatar.poses ?? 0) > 0, null, { timeout: 60_000, polling: 50 });
const firstPoseS = (Date.now() - openedAt) / 1000;
await page.waitForFunction(() => (window.uip?.avatar.poses ?? 0) > 30, null, { timeout: 60_000, polling: 200 });
await page.evaluate(() => window.uip.session.perf.reset());
const fps = [];
for (let s = 0; s < seconds; s++) {
  await page.waitForTimeout(1000);
  fps.push(await page.evaluate(() => window.uip.avatar.fps));
}
const perf = await page.evaluate(() => window.uip.session.perf.snapshot());
const renderer = await page.evaluate(() => window.uip.avatar.lite ? 'software (lite)' : 'GPU');
// The same with the avatar not drawn: the pipeline's own latency, without the page's
// animation frames in the way of its messages.
await page.evaluate(() => {
  window.uip.avatar.stop();
  window.uip.session.perf.reset();
});
await page.waitForTimeout(Math.min(seconds, 10) * 1000);
const bare = await page.evaluate(() => window.uip.session.perf.snapshot());
await browser.close();
await server.close();
fps.sort((a, b) => a - b);
const result = {
  seconds,
  first_pose_s: +firstPoseS.toFixed(2),
  latency_median_ms: +perf.latencyMedianMs.toFixed(2),
  latency_p95_ms: +perf.latencyP95Ms.toFixed(2),
  latency_parts_median_ms: Object.fromEntries(Object.entries(perf.latencyPartsMs).map(([k, v]) => [k, +v.toFixed(2)])),
  fusion_ms_per_frame: +perf.coreMsPerFrame.toFixed(3),
  model_ms_per_frame: +perf.modelMsPerFrame.toFixed(3),
  frames: perf.frames,
  frames_missing: perf.droppedFrames,
  latency_median_ms_avatar_not_drawn: +bare.latencyMedianMs.toFixed(2),
  latency_p95_ms_avatar_not_drawn: +bare.latencyP95Ms.toFixed(2),
  latency_parts_median_ms_avatar_not_drawn: Object.fromEntries(Object.entries(bare.latencyPartsMs).map(([k, v]) => [k, +v.toFixed(2)])),
  model_ms_per_frame_avatar_not_drawn: +bare.modelMsPerFrame.toFixed(3),
  render_fps_median: fps[fps.length >> 1],
  render_fps_min: fps[0],
  renderer,
  cpus: cpus().length,
  load_avg_1m: +loadavg()[0].toFixed(2),
};
console.log(JSON.stringify(result));

const parts = (p) => `${p.toWorker} / ${p.inWorker} / ${p.backToPage}`;
if (process.argv.includes('--write')) {
  const path = new URL('../../docs/results/performance.md', import.meta.url);
  const doc = readFileSync(path, 'utf8');
  const start = '<!-- browser-live:start -->';
  const end = '<!-- browser-live:end -->';
  const body = `${start}
Measured by \`node tests/bench/browser-live.mjs ${seconds} --write\` (after \`npx vite build\`):
headless Chromium, ${result.renderer} WebGL, ${result.cpus} CPU cores, 1-minute load average ${result.load_avg_1m} at the end.
Demo stream, six nodes at 100 Hz, ${seconds} s after the warm-up.

| figure | value | target |
|---|---|---|
| packet → pose latency, median, avatar drawn | ${result.latency_median_ms} ms | ≤ 10 ms |
| packet → pose latency, 95th percentile, avatar drawn | ${result.latency_p95_ms} ms | |
| its parts (medians): to the worker / the step there / back to the page | ${parts(result.latency_parts_median_ms)} ms | |
| packet → pose latency, median (95 %), avatar not drawn | ${result.latency_median_ms_avatar_not_drawn} (${result.latency_p95_ms_avatar_not_drawn}) ms | |
| its parts, avatar not drawn | ${parts(result.latency_parts_median_ms_avatar_not_drawn)} ms | |
| fusion core per frame (worker), median | ${result.fusion_ms_per_frame} ms | |
| pose model per frame (worker, onnxruntime-web wasm), median, avatar drawn (not drawn) | ${result.model_ms_per_frame} (${result.model_ms_per_frame_avatar_not_drawn}) ms | |
| model frames received / missing | ${result.frames} / ${result.frames_missing} | |
| avatar render loop, median (min) of ${seconds} one-second counts | ${result.render_fps_median} (${result.render_fps_min}) fps | ≥ 55 fps |
| first pose on the avatar after opening the page | ${result.first_pose_s} s | ≤ 5 s |
${end}`;
  const next = doc.includes(start) ? doc.replace(new RegExp(`${start}[\\s\\S]*?${end}`), body) : `${doc.trimEnd()}\n\n## Live capture in the browser\n\n${body}\n`;
  writeFileSync(path, next);
}
