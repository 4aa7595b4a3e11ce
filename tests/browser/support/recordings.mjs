// Helpers for the recordings tests: a page of the app without Web Bluetooth (the demo
// runs), downloads read back as bytes, and a recording with a real pose built in the
// page by the app's own library from the committed demo stream and the retargeted CMU
// clip (public/viewer/cmu-02_01.json) until the pose model lands in the worker.
import { readFile } from 'node:fs/promises';

export async function appPage(browser, url, { viewport = { width: 1280, height: 900 }, acceptDownloads = true } = {}) {
  const context = await browser.newContext({ viewport, acceptDownloads });
  await context.addInitScript(() => {
    delete Navigator.prototype.bluetooth;
  });
  const page = await context.newPage();
  await page.goto(url);
  await page.getByTestId('recordings').waitFor({ state: 'visible' });
  return { context, page };
}

/** Clicks `selector` and returns the downloaded file: {name, bytes}. */
export async function downloadOf(page, click) {
  const [download] = await Promise.all([page.waitForEvent('download', { timeout: 30_000 }), click()]);
  const path = await download.path();
  return { name: download.suggestedFilename(), bytes: new Uint8Array(await readFile(path)) };
}

/** Exports the library row `id` in `format`; returns the download. */
export async function exportRow(page, id, format) {
  const row = page.locator(`li[data-id="${id}"]`);
  await row.locator('select.rec-format').selectOption(format);
  return downloadOf(page, () => row.locator('button.rec-export').click());
}

/** Adds a recording with pose frames (the CMU 02_01 clip, 30 fps, on the layout the app
 * wrote before the frame fields took the core's names: `pose_wxyz` and `root_m`, the
 * world pelvis) and the demo's raw stream to the page's library; returns its id. The
 * library reads it under today's names, as it reads any such old recording. */
export async function addPoseRecording(page, name = 'cmu walk with pose') {
  return page.evaluate(async (name) => {
    const { library } = globalThis.uip;
    const clip = await (await fetch('viewer/cmu-02_01.json')).json();
    const gz = new Uint8Array(await (await fetch('demo/cmu-02_01.uipraw.gz')).arrayBuffer());
    const rawFile = new Uint8Array(await new Response(new Blob([gz]).stream().pipeThrough(new DecompressionStream('gzip'))).arrayBuffer());
    const raw = await library.bridge.parseRawStream(new AbortController().signal, rawFile);
    const layout = { stride: 100, time_s: [0, 1], pose_wxyz: [1, 96], root_m: [97, 3] };
    const frames = new Float32Array(clip.frames.length * 100);
    clip.frames.forEach((f, i) => {
      frames[i * 100] = i / clip.fps;
      f.rot_wxyz.forEach((q, j) => frames.set(q, i * 100 + 1 + j * 4));
      frames.set(f.root_m, i * 100 + 97);
    });
    const entry = await library.add({
      manifest: {
        format: 'uip-recording',
        version: 1,
        id: '',
        name,
        created_utc: '2026-12-13T12:00:00.000Z',
        duration_s: raw.timesUs[raw.timesUs.length - 1] / 1e6,
        app: { name: 'ultra-inertial-poser', version: 'test' },
        core: { kind: 'pipeline', protocol_version: 1 },
        model: { name: 'cmu-02_01 retargeted clip (stand-in for the model)' },
        source: 'demo',
        body_height_m: clip.height_m,
        pipeline_config: { model_rate_hz: 60, body_height_m: clip.height_m },
        calibration: [],
        restarts_us: [],
        session_offset_ms: 0,
        frames: { layout },
        recovered: false,
      },
      raw,
      frames,
    });
    await globalThis.uip.refresh?.();
    return entry.id;
  }, name);
}
