// The app's service worker (hand-written; docs/web.md "Offline"). After one visit the
// app starts, captures and replays with no network: the build lists every file it
// emits (app shell, worker, wasm, avatar, demo, models when present) in PRECACHE below,
// and install puts them all in one cache named after the build's content hash. Pages
// are network-first (an online visit gets the newest build), everything else
// cache-first. Cached responses keep their headers, so the COOP/COEP of the server
// still apply and the page stays cross-origin isolated offline.
/* global self, caches, fetch, URL, Response */
const BUILD = '__UIP_BUILD__';
const PRECACHE = /** @type {string[]} */ (__UIP_PRECACHE__);
const CACHE = `uip-${BUILD}`;

self.addEventListener('install', (event) => {
  event.waitUntil(
    caches
      .open(CACHE)
      .then((cache) => cache.addAll(PRECACHE.map((p) => new Request(new URL(p, self.registration.scope), { cache: 'reload' }))))
      .then(() => self.skipWaiting()),
  );
});

self.addEventListener('activate', (event) => {
  event.waitUntil(
    caches
      .keys()
      .then((keys) => Promise.all(keys.filter((k) => k.startsWith('uip-') && k !== CACHE).map((k) => caches.delete(k))))
      .then(() => self.clients.claim()),
  );
});

self.addEventListener('fetch', (event) => {
  const request = event.request;
  if (request.method !== 'GET' || new URL(request.url).origin !== self.location.origin) return;
  if (request.mode === 'navigate') {
    // ?session=… and other queries load the same page.
    event.respondWith(
      fetch(request).catch(async () => (await caches.match(request, { ignoreSearch: true })) ?? (await caches.match(new URL('./', self.registration.scope).href)) ?? Response.error()),
    );
    return;
  }
  event.respondWith(caches.match(request).then((hit) => hit ?? fetch(request)));
});
