// Browser bench of recordings (docs/results/performance.md, "Recordings"): a 10-minute
// demo capture (the committed demo stream looped, a core restart at each loop, as the
// app records it) is built in the page, written as a .uiprec by the app, then timed in
// headless Chromium: opening it for replay (unzip, checksums, the core's raw-stream
// reader in the worker) and re-processing every packet through a fresh worker pipeline.
// Memory: performance.measureUserAgentSpecificMemory (page + workers) around each step.
// Usage: npx vite build && node tests/bench/recordings-browser.mjs [minutes]
import { launch } from '../browser/support/browser.mjs';
import { serveDist } from '../browser/support/server.mjs';

const minutes = Number(process.argv[2] ?? 10);
const server = await serveDist();
const browser = await launch({ bluetooth: false });
try {
  const context = await browser.newContext();
  const page = await context.newPage();
  await page.goto(server.url);
  await page.getByTestId('recordings').waitFor();
  const result = await page.evaluate(async (minutes) => {
    const { library } = globalThis.uip;
    const signal = new AbortController().signal;
    const memory = async () => {
      if (!performance.measureUserAgentSpecificMemory) return null;
      const m = await performance.measureUserAgentSpecificMemory();
      return Math.round(m.bytes / 1e6);
    };
    const gz = new Uint8Array(await (await fetch('demo/cmu-02_01.uipraw.gz')).arrayBuffer());
    const file = new Uint8Array(await new Response(new Blob([gz]).stream().pipeThrough(new DecompressionStream('gzip'))).arrayBuffer());
    const demo = await library.bridge.parseRawStream(signal, file);
    const n = demo.lengths.length;
    const periodUs = demo.timesUs[n - 1] + (demo.timesUs[n - 1] - demo.timesUs[0]) / (n - 1);
    const loops = Math.ceil((minutes * 60e6) / periodUs);
    const raw = {
      bytes: new Uint8Array(demo.bytes.length * loops),
      lengths: new Uint32Array(n * loops),
      timesUs: new Float64Array(n * loops),
      links: new Uint8Array(n * loops),
    };
    const restarts = [];
    // Each pass calibrates on the demo's still T-pose (as the app does live), so the pose
    // model runs on every pass, in the recorded frames and in the re-processing.
    const [stillA, stillB] = (await (await fetch('demo/index.json')).json()).streams[0].calibration.still_s;
    const calibration = [];
    for (let l = 0; l < loops; l++) {
      const passMs = (demo.timesUs[0] + l * periodUs) / 1000;
      for (const step of ['still', 'tpose']) calibration.push({ step, start_ms: passMs + stillA * 1000, end_ms: passMs + stillB * 1000, ok: true });
    }
    for (let l = 0; l < loops; l++) {
      raw.bytes.set(demo.bytes, l * demo.bytes.length);
      raw.lengths.set(demo.lengths, l * n);
      raw.links.set(demo.links, l * n);
      for (let i = 0; i < n; i++) raw.timesUs[l * n + i] = demo.timesUs[i] + l * periodUs;
      if (l > 0) restarts.push(raw.timesUs[l * n - 1]);
    }
    const base = {
      format: 'uip-recording', version: 1, id: 'bench', name: `bench ${minutes} min`, created_utc: new Date().toISOString(),
      duration_s: raw.timesUs[raw.timesUs.length - 1] / 1e6, app: { name: 'ultra-inertial-poser', version: 'bench' },
      core: { kind: 'pipeline', protocol_version: 1 }, model: null, source: 'demo', body_height_m: 1.75,
      pipeline_config: { model_rate_hz: 60, body_height_m: 1.75 }, calibration, restarts_us: restarts,
      session_offset_ms: 0, recovered: false,
    };
    // The "recorded" frames: one pass of the core (as a live capture would have made them).
    const first = await globalThis.uip.reprocess({ manifest: { ...base, frames: { layout: { stride: 1, time_s: 0 } } }, raw, frames: new Float32Array(0) });
    const rec = { manifest: { ...base, frames: { layout: first.layout } }, raw, frames: first.frames };
    const fileBytes = await library.file(rec);
    const mem0 = await memory();
    let t = performance.now();
    const opened = await library.open(fileBytes);
    const openMs = performance.now() - t;
    const mem1 = await memory();
    t = performance.now();
    const again = await globalThis.uip.reprocess(opened);
    const reprocessMs = performance.now() - t;
    const mem2 = await memory();
    const durationS = base.duration_s;
    return {
      minutes,
      duration_s: durationS,
      notifications: raw.lengths.length,
      frames: opened.frames.length / first.layout.stride,
      stride: first.layout.stride,
      file_mb: fileBytes.length / 1e6,
      open_ms: openMs,
      open_x_real_time: (durationS * 1000) / openMs,
      reprocess_ms: reprocessMs,
      reprocess_x_real_time: (durationS * 1000) / reprocessMs,
      reprocessed_frames: again.frameCount,
      posed_frames: (() => {
        const at = again.layout.pose_local_wxyz?.[0];
        if (at === undefined) return 0;
        let k = 0;
        for (let f = 0; f < again.frameCount; f++) if (Number.isFinite(again.frames[f * again.layout.stride + at])) k++;
        return k;
      })(),
      memory_mb: { before_open: mem0, after_open: mem1, after_reprocess: mem2 },
      core: again.coreKind,
    };
  }, minutes);
  console.log(JSON.stringify(result));
  console.log(
    `recordings (${minutes} min, ${result.file_mb.toFixed(1)} MB file): open for replay ${result.open_ms.toFixed(0)} ms = ${result.open_x_real_time.toFixed(0)}× real time; ` +
      `re-process ${result.reprocess_ms.toFixed(0)} ms = ${result.reprocess_x_real_time.toFixed(1)}× real time; memory (MB, page + workers) ${JSON.stringify(result.memory_mb)}`,
  );
} finally {
  await browser.close();
  await server.close();
}
