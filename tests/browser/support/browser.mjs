// Launches Debian's Chromium headless through playwright-core (which never downloads a
// browser), with the flags this project's tests need.
import { after, before } from 'node:test';
import { chromium } from 'playwright-core';
import { serveDist } from './server.mjs';

export const CHROMIUM = process.env.CHROMIUM_PATH ?? '/usr/bin/chromium';

/** Flags every test uses; Web Bluetooth is added unless `bluetooth: false`. */
export const BASE_FLAGS = [
  '--no-sandbox',
  '--disable-background-networking',
  '--disable-component-update',
  '--disable-sync',
  '--enable-unsafe-swiftshader',
];

export async function launch({ bluetooth = true } = {}) {
  return chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: [...BASE_FLAGS, ...(bluetooth ? ['--enable-features=WebBluetooth', '--enable-experimental-web-platform-features'] : [])],
  });
}

/** Collects page errors and console errors, so a test can assert there were none. */
export function watchErrors(page) {
  const errors = [];
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  page.on('console', (m) => {
    if (m.type() === 'error') errors.push(`console: ${m.text()}`);
  });
  return errors;
}

/** Polls `fn` in the page until it returns truthy; returns its value. */
export async function until(page, fn, arg, { timeout = 15_000, what = 'condition' } = {}) {
  const handle = await page.waitForFunction(fn, arg, { timeout, polling: 100 }).catch((e) => {
    throw new Error(`timed out waiting for ${what}: ${e.message.split('\n')[0]}`);
  });
  return handle.jsonValue();
}

/**
 * Records every value `attr` of the element at `selector` takes (with its text), from
 * now on, so a test can check a state it might be too slow to poll (a short
 * `reconnecting`). Returns a function that reads the record.
 */
export async function recordStates(page, selector, attr) {
  await page.evaluate(
    ({ selector, attr }) => {
      const log = ((window.__recorded ??= {})[selector] = []);
      const push = () => {
        const el = document.querySelector(selector);
        if (!el) return;
        const value = el.getAttribute(attr);
        const last = log.at(-1);
        if (!last || last.value !== value || last.text !== el.textContent) log.push({ value, text: el.textContent });
      };
      new MutationObserver(push).observe(document.body, { subtree: true, attributes: true, childList: true, characterData: true });
      push();
    },
    { selector, attr },
  );
  return () => page.evaluate((s) => window.__recorded[s], selector);
}

/**
 * The set-up every browser test file shares: registers `before` (serve the built app,
 * launch Chromium) and `after` (close both) hooks, and returns their handle, whose
 * `server` and `browser` are there once `before` has run.
 */
export function useApp({ bluetooth = true } = {}) {
  const app = { server: undefined, browser: undefined };
  before(async () => {
    app.server = await serveDist();
    app.browser = await launch({ bluetooth });
  });
  after(async () => {
    await app.browser?.close();
    await app.server?.close();
  });
  return app;
}
