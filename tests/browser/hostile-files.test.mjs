// Hostile files and links in headless Chromium (docs/recording-format.md "Limits"): the
// freeze file is refused within 1 s and a session with bad calibration fails its
// re-processing with a reason; every bomb is refused with page + worker memory under
// 500 MB (performance.measureUserAgentSpecificMemory, sampled through the refusal); a
// ?session= link that hangs times out with a message, one over the size cap is refused
// before its body is read, a slow one shows progress and can be cancelled; an import in
// one tab and a recovery in another leave both sessions whole; an import cut short by a
// closed tab is rolled back; a recording keeps what arrived from the moment Record was
// pressed. Bombs are built here in milliseconds (tests/support/hostile-files.mjs).
import assert from 'node:assert/strict';
import { mkdtemp, open as openFile, rm } from 'node:fs/promises';
import { createServer } from 'node:http';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { after, before, test } from 'node:test';
import { chromium } from 'playwright-core';
import { BASE_FLAGS, CHROMIUM, until, watchErrors } from './support/browser.mjs';
import { appPage } from './support/recordings.mjs';
import { serveDist } from './support/server.mjs';
import { FIXTURE, fixtureParts, freezeFile, gzipBomb, rawStream, recording, zerosDeflated, zip } from '../support/hostile-files.mjs';

const MB = 1e6;
const app = { server: undefined, browser: undefined, links: undefined, tmp: undefined };

/** A second origin serving hostile links (CORS-enabled, as a shared link must be). */
async function serveLinks() {
  const open = new Set();
  const server = createServer((req, res) => {
    open.add(res);
    res.on('close', () => open.delete(res));
    const cors = { 'Access-Control-Allow-Origin': '*', 'Cache-Control': 'no-store' };
    if (req.url.startsWith('/hang')) return; // never answers
    if (req.url.startsWith('/huge')) {
      // Declares 2 GB and would send it, if read.
      res.writeHead(200, { ...cors, 'Content-Type': 'application/zip', 'Content-Length': String(2e9) });
      const chunk = Buffer.alloc(1 << 20);
      const pump = () => {
        while (res.write(chunk));
      };
      res.on('drain', pump);
      return pump();
    }
    if (req.url.startsWith('/slow')) {
      // The fixture, 4 KiB every 100 ms.
      res.writeHead(200, { ...cors, 'Content-Type': 'application/zip', 'Content-Length': String(FIXTURE.length) });
      let at = 0;
      const timer = setInterval(() => {
        if (at >= FIXTURE.length || res.destroyed) return clearInterval(timer), res.end();
        res.write(FIXTURE.subarray(at, (at += 4096)));
      }, 100);
      return res.on('close', () => clearInterval(timer));
    }
    res.writeHead(404, cors).end();
  });
  await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
  return {
    url: `http://127.0.0.1:${server.address().port}/`,
    close: () => new Promise((resolve) => (open.forEach((r) => r.destroy()), server.close(resolve), server.closeAllConnections())),
  };
}

before(async () => {
  app.server = await serveDist();
  app.links = await serveLinks();
  app.tmp = await mkdtemp(join(tmpdir(), 'uip-hostile-'));
  // Eager memory measurement: the answer at once, not at the next GC.
  app.browser = await chromium.launch({ executablePath: CHROMIUM, headless: true, args: [...BASE_FLAGS, '--enable-blink-features=ForceEagerMeasureMemory', '--js-flags=--expose-gc'] });
});
after(async () => {
  await app.browser?.close();
  await app.server?.close();
  await app.links?.close();
  if (app.tmp) await rm(app.tmp, { recursive: true, force: true });
});

/** Polls `fn` (async, in the page) until it answers truthy. */
async function untilAsync(page, fn, what, timeout = 30_000) {
  const t0 = Date.now();
  while (!(await page.evaluate(fn))) {
    if (Date.now() - t0 > timeout) throw new Error(`timed out waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 50));
  }
}

/** Sets `files` on the import input and waits for the error naming `name`; returns it. */
async function importRefused(page, file, name) {
  await page.setInputFiles('#rec-import-file', file);
  await until(page, (n) => document.querySelector('[data-testid=rec-error]')?.textContent.includes(n), name, { timeout: 30_000, what: `error for ${name}` });
  return page.$eval('[data-testid=rec-error]', (e) => e.textContent);
}

/** Starts sampling page + worker memory in the page; `stop()` answers the peak, bytes. */
async function sampleMemory(page) {
  await page.evaluate(() => {
    const s = (window.__memory = { peak: 0, samples: 0, running: true });
    void (async () => {
      while (s.running) {
        const m = await performance.measureUserAgentSpecificMemory();
        s.peak = Math.max(s.peak, m.bytes);
        s.samples++;
        await new Promise((r) => setTimeout(r, 20));
      }
    })();
  });
  return {
    stop: () =>
      page.evaluate(async () => {
        const s = window.__memory;
        // One more after the refusal, before anything is collected on purpose.
        const m = await performance.measureUserAgentSpecificMemory();
        s.running = false;
        return { peak: Math.max(s.peak, m.bytes), samples: s.samples + 1 };
      }),
  };
}

test('the freeze file is refused within 1 s; a stored session with bad calibration fails re-processing with the reason', async (t) => {
  const { context, page } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const errors = watchErrors(page);
  // Timed in the page, from the file's arrival (the input's change event) to the message.
  await page.evaluate(() => {
    const input = document.querySelector('#rec-import-file');
    input.addEventListener('change', () => (window.__changedAt = performance.now()), { capture: true });
    const error = document.querySelector('[data-testid=rec-error]');
    new MutationObserver(() => (window.__errorAt ??= error.textContent ? performance.now() : undefined)).observe(error, { childList: true, characterData: true, subtree: true });
  });
  const text = await importRefused(page, { name: 'freeze.uiprec', mimeType: 'application/zip', buffer: Buffer.from(freezeFile()) }, 'freeze.uiprec');
  const ms = await page.evaluate(() => window.__errorAt - window.__changedAt);
  assert.match(text, /freeze\.uiprec was not imported: recording file: manifest field calibration\[0\] lacks start_ms and end_ms/);
  assert.ok(ms < 1000, `refused in ${ms} ms`);
  // The same calibration in a session of the library (never through the file reader):
  // Re-process stops with the reason instead of hanging on "Re-processing...".
  const id = await page.evaluate(async (bytes) => {
    const { library } = globalThis.uip;
    const rec = await library.open(new Uint8Array(bytes));
    const entry = await library.add({ ...rec, manifest: { ...rec.manifest, calibration: [{ step: 'tpose', start_ms: 1000, end_ms: 'later', ok: true }] } });
    await globalThis.uip.refresh();
    return entry.id;
  }, [...FIXTURE]);
  await page.evaluate((id) => {
    const button = document.querySelector(`li[data-id="${id}"] button.rec-reprocess`);
    button.addEventListener('click', () => (window.__clickedAt = performance.now()), { capture: true });
    const compare = document.querySelector('[data-testid=rec-compare]');
    new MutationObserver(() => compare.dataset.state === 'failed' && (window.__failedAt ??= performance.now())).observe(compare, { attributes: true });
  }, id);
  await page.locator(`li[data-id="${id}"] button.rec-reprocess`).click();
  await until(page, () => document.querySelector('[data-testid=rec-compare]')?.dataset.state === 'failed', null, { timeout: 5000, what: 're-processing refused' });
  const reprocessMs = await page.evaluate(() => window.__failedAt - window.__clickedAt);
  assert.match(await page.textContent('[data-testid=rec-compare]'), /stopped: recording file: manifest field calibration\[0\] lacks start_ms and end_ms/);
  assert.ok(reprocessMs < 1000, `re-processing refused in ${reprocessMs} ms`);
  t.diagnostic(`freeze file refused ${ms.toFixed(0)} ms after it arrived; re-processing of the bad session refused ${reprocessMs.toFixed(0)} ms after the click`);
  // The page is alive: it answers at once.
  assert.equal(await page.evaluate(() => 1 + 1), 2);
  assert.deepEqual(errors, []);
  await context.close();
});

test('every bomb is refused with page + worker memory under 500 MB', async (t) => {
  const { context, page } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const errors = watchErrors(page);
  const p = fixtureParts();
  const gib = zerosDeflated(2 ** 30);
  const m2M = structuredClone(p.manifest);
  m2M.raw.notifications = 2_000_000;
  const cases = [
    // An extra entry inflating to 1 GiB beside a valid recording.
    ['extra-entry.uiprec', recording(p, { extra: [{ name: 'padding.bin', ...gib }] }), /unexpected entry|holds 4 entries/],
    // raw.uipraw declaring (truthfully) 1 GiB.
    ['big-raw.uiprec', zip([{ name: 'manifest.json', data: Buffer.from(JSON.stringify(p.manifest)) }, { name: 'raw.uipraw', ...gib }, { name: 'frames.f32', data: p.frames }]), /over the limit of 256 MiB/],
    // raw.uipraw declaring 4 KiB and inflating to 1 GiB.
    ['lying-raw.uiprec', zip([{ name: 'manifest.json', data: Buffer.from(JSON.stringify(p.manifest)) }, { name: 'raw.uipraw', ...gib, size: 4096 }, { name: 'frames.f32', data: p.frames }]), /inflates to more than the 4096 bytes/],
    // 2 million notifications with valid checksums.
    ['notifications.uiprec', recording({ ...p, manifest: m2M, raw: rawStream(2_000_000) }), /raw\.notifications is 2000000/],
    // A 1 GiB gzip bomb.
    ['bomb.uiprec.gz', gzipBomb(2 ** 30), /inflates more than 100-fold/],
  ];
  const memory = await sampleMemory(page);
  for (const [name, bytes, why] of cases) {
    const text = await importRefused(page, { name, mimeType: 'application/octet-stream', buffer: Buffer.from(bytes) }, name);
    assert.match(text, why, name);
    t.diagnostic(`${name} (${(bytes.length / MB).toFixed(2)} MB): ${text}`);
  }
  // A 1.5 GiB raw stream opened for replay (a sparse file: nothing written to disk).
  const rawPath = join(app.tmp, 'huge.uipraw');
  const fh = await openFile(rawPath, 'w');
  await fh.write(Buffer.from('UIPRAW\x01\x00', 'latin1'), 0, 8, 0);
  await fh.truncate(1.5 * 2 ** 30);
  await fh.close();
  await page.setInputFiles('.source input[type=file]', rawPath);
  await until(page, () => /over the limit of 512 MiB/.test(document.querySelector('[data-testid=source-error]')?.textContent ?? ''), null, { timeout: 30_000, what: 'huge raw stream refused' });
  const { peak, samples } = await memory.stop();
  t.diagnostic(`peak page + worker memory over ${samples} samples: ${(peak / MB).toFixed(0)} MB`);
  assert.ok(peak < 500 * MB, `peak ${(peak / MB).toFixed(0)} MB`);
  // Nothing was stored, and the page still imports a good file.
  await page.setInputFiles('#rec-import-file', { name: 'good.uiprec', mimeType: 'application/zip', buffer: Buffer.from(FIXTURE) });
  await until(page, () => document.querySelectorAll('[data-testid=rec-list] li[data-id]').length === 1, null, { what: 'good file imported' });
  assert.deepEqual(errors, []);
  await context.close();
});

test('?session= links: a hanging one times out with a message, one over the cap is refused unread, a slow one shows progress and cancels', async (t) => {
  const link = (path) => `${app.server.url}?session=${encodeURIComponent(app.links.url + path)}`;
  const { context, page } = await appPage(app.browser, link('hang.uiprec'));
  const t0 = Date.now();
  await until(page, () => /timed out/.test(document.querySelector('[data-testid=rec-error]')?.textContent ?? ''), null, { timeout: 30_000, what: 'hanging link timed out' });
  const hangMs = Date.now() - t0;
  assert.match(await page.textContent('[data-testid=rec-error]'), /Could not open the recording at .*hang\.uiprec: no data for 15 s \(the link timed out\)/);
  assert.ok(hangMs < 25_000, `timed out after ${hangMs} ms`);
  t.diagnostic(`hanging link: message after ${hangMs} ms`);

  await page.goto(link('huge.uiprec'));
  await until(page, () => /over the limit/.test(document.querySelector('[data-testid=rec-error]')?.textContent ?? ''), null, { timeout: 15_000, what: 'huge link refused' });
  assert.match(await page.textContent('[data-testid=rec-error]'), /huge\.uiprec: recording file: the file is over the limit of 512 MiB \(1907 MiB\)/);

  await page.goto(link('slow.uiprec'));
  await until(page, () => / of .* \(\d+ %\)/.test(document.querySelector('[data-testid=rec-url-progress]')?.textContent ?? ''), null, { what: 'progress shown' });
  assert.match(await page.textContent('[data-testid=rec-url-progress]'), /Opening .*slow\.uiprec… \d+\.\d MB of 0\.1 MB \(\d+ %\)/);
  await page.click('#rec-url-cancel');
  await until(page, () => /was cancelled/.test(document.querySelector('[data-testid=rec-error]')?.textContent ?? ''), null, { what: 'cancelled' });
  assert.equal(await page.locator('li[data-id="read-only"]').count(), 0);
  await context.close();
});

/** In the page: a recording of `n` notifications (16 random bytes each, 2 ms apart: a
 * repeated one would be refused as a zip bomb) as a `.uiprec` made by the app's own
 * writer, kept in `window.__bigFile`. */
async function bigRecordingFile(page, n) {
  await page.evaluate(async ([fixture, n]) => {
    const { library } = globalThis.uip;
    const rec = await library.open(new Uint8Array(fixture));
    const raw = { bytes: new Uint8Array(16 * n), lengths: new Uint32Array(n).fill(16), timesUs: new Float64Array(n), links: new Uint8Array(n).fill(255) };
    for (let at = 0; at < raw.bytes.length; at += 65536) crypto.getRandomValues(raw.bytes.subarray(at, at + 65536));
    for (let i = 0; i < n; i++) raw.timesUs[i] = i * 2000;
    const manifest = { ...rec.manifest, duration_s: (n * 2000) / 1e6 };
    window.__bigFile = await library.file({ manifest, raw, frames: rec.frames });
  }, [[...FIXTURE], n]);
}

test('an import in one tab and a recovery in another leave both sessions whole (and the import\'s memory is given back); an import cut short is rolled back', async (t) => {
  const { context, page: a } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const errors = watchErrors(a);
  // An interrupted recording (its tab gone: no lock), one stored chunk.
  const orphan = await a.evaluate(async (fixture) => {
    const { library } = globalThis.uip;
    const rec = await library.open(new Uint8Array(fixture));
    const id = crypto.randomUUID();
    const entry = { id, name: 'interrupted', createdMs: Date.now(), state: 'recording', manifest: { ...rec.manifest, id }, chunks: 1, notifications: rec.raw.lengths.length, frameCount: 86, bytes: 1, lastUs: rec.raw.timesUs.at(-1) };
    await library.store.append(entry, { id, seq: 0, raw: rec.raw, frames: rec.frames });
    return id;
  }, [...FIXTURE]);
  const notifications = 1_200_000; // 600 chunks
  await bigRecordingFile(a, notifications);
  /** Page + worker memory after a collection, bytes. */
  const settled = (page) => page.evaluate(async () => (globalThis.gc(), (await performance.measureUserAgentSpecificMemory()).bytes));
  const memoryBefore = await settled(a);
  // Tab A imports it, held after its fifth chunk (the real store writes every chunk; the
  // gate only decides when the sixth goes) so that tab B opens mid-import however fast
  // or slow the machine is.
  await a.evaluate(() => {
    const store = globalThis.uip.library.store;
    const append = store.append.bind(store);
    window.__gate = new Promise((r) => (window.__openGate = r));
    store.append = async (entry, chunk) => (chunk.seq === 5 && (await window.__gate), append(entry, chunk));
    window.__import = globalThis.uip.library.import(window.__bigFile).then((e) => e.id);
  });
  await untilAsync(a, () => globalThis.uip.library.store.list().then((l) => l.some((s) => s.state === 'importing' && s.chunks === 5)), 'import under way');
  const b = await context.newPage();
  const errorsB = watchErrors(b);
  await b.goto(`${app.server.url}?demo=0`);
  const notice = b.getByTestId('rec-recover');
  await notice.waitFor({ state: 'visible' });
  assert.equal(await notice.getAttribute('data-id'), orphan, 'the recording is offered, not the import');
  const during = await a.evaluate(() => globalThis.uip.library.store.list().then((l) => l.map((s) => `${s.state}:${s.chunks}`)));
  assert.ok(during.some((s) => s.startsWith('importing')), `the import is still being written: ${during}`);
  await b.click('#rec-recover-yes');
  await until(b, (id) => !!document.querySelector(`li[data-id="${id}"][data-recovered="true"]`), orphan, { what: 'orphan recovered' });
  const imported = await a.evaluate(() => (window.__openGate(), window.__import));
  // The file was parsed in a worker of its own, stopped after: its memory is back.
  const memoryAfter = await settled(a);
  const fileMB = (await a.evaluate(() => window.__bigFile.length)) / MB;
  t.diagnostic(`page + worker memory ${(memoryBefore / MB).toFixed(0)} MB before the import of a ${fileMB.toFixed(0)} MB file, ${(memoryAfter / MB).toFixed(0)} MB after`);
  assert.ok(memoryAfter - memoryBefore < 0.25 * fileMB * MB, `memory grew by ${((memoryAfter - memoryBefore) / MB).toFixed(0)} MB`);
  const check = await b.evaluate(async ([orphan, imported]) => {
    const { library } = globalThis.uip;
    const [o, i] = [await library.load(orphan), await library.load(imported)];
    const entries = await library.store.list();
    return {
      orphan: o.raw.lengths.length,
      imported: i.raw.lengths.length,
      states: entries.map((e) => e.state).sort(),
      chunks: entries.find((e) => e.id === imported).chunks,
      stored: (await library.store.chunks(imported)).length,
    };
  }, [orphan, imported]);
  assert.equal(check.orphan, 341, 'the recovered recording keeps its chunk');
  assert.equal(check.imported, notifications, 'the import is whole');
  assert.equal(check.stored, check.chunks);
  assert.deepEqual(check.states, ['done', 'done']);

  // An import whose tab closes halfway is rolled back by the next tab that opens, and
  // never offered for recovery.
  await a.evaluate(() => {
    window.__gate = new Promise(() => undefined); // never opens: the tab closes first
    void globalThis.uip.library.import(window.__bigFile).catch(() => undefined);
  });
  await untilAsync(a, () => globalThis.uip.library.store.list().then((l) => l.some((s) => s.state === 'importing' && s.chunks === 5)), 'second import under way');
  await a.close();
  await b.reload();
  await b.getByTestId('recordings').waitFor();
  await untilAsync(b, () => globalThis.uip.library.store.list().then((l) => l.length === 2 && l.every((s) => s.state === 'done')), 'the cut import rolled back');
  assert.equal(await b.getByTestId('rec-recover').isHidden(), true);
  assert.deepEqual([...errors, ...errorsB], []);
  await context.close();
});

test('a recording stores what arrived from the moment Record was pressed', async () => {
  const { context, page } = await appPage(app.browser, `${app.server.url}?demo=0`);
  const errors = watchErrors(page);
  await page.click('#source-demo');
  await until(page, () => document.querySelector('[data-testid=source-state]')?.dataset.kind === 'demo', null, { what: 'demo running' });
  await page.waitForTimeout(1000);
  // Every notification the session hands out after the press, as the page saw it.
  await page.evaluate(() => {
    const seen = (window.__seen = []);
    globalThis.uip.session.received.on((n) => n !== 'restarted' && seen.push(Array.from(n.bytes.subarray(0, 16)).join(',')));
    // Where the press falls among them (a capturing listener runs before the button's).
    addEventListener('click', (e) => e.target.id === 'rec-start' && (window.__pressedAt = seen.length), { capture: true });
  });
  await page.click('#rec-start');
  await page.waitForTimeout(1500);
  await page.click('#rec-stop');
  await page.locator('[data-testid=rec-list] li[data-id]').first().waitFor();
  const { seen, stored, pressedAt } = await page.evaluate(async () => {
    const id = (await globalThis.uip.library.store.list())[0].id;
    const rec = await globalThis.uip.library.load(id);
    const stored = [];
    let at = 0;
    for (let i = 0; i < rec.raw.lengths.length; i++) {
      stored.push(Array.from(rec.raw.bytes.subarray(at, at + Math.min(16, rec.raw.lengths[i]))).join(','));
      at += rec.raw.lengths[i];
    }
    return { seen: window.__seen, stored, pressedAt: window.__pressedAt };
  });
  // The first stored notification is the first one after the press.
  const first = seen.indexOf(stored[0], pressedAt);
  assert.equal(first, pressedAt, `the first stored notification is number ${first} of those seen, the press came after ${pressedAt} (stored ${stored.length}, seen ${seen.length})`);
  const missing = seen.slice(first, first + stored.length).filter((s, i) => s !== stored[i]).length;
  assert.equal(missing, 0);
  assert.deepEqual(errors, []);
  await context.close();
});
