// The app's service worker (Workbox, built by vite-plugin-pwa; docs/web.md "Offline").
// After one visit the app starts, captures and replays with no network: the build lists
// every file it emits (app shell, workers, wasm, avatar, demo, model) in the precache
// manifest, and Workbox keeps them by content revision. Pages are network-first (an
// online visit gets the newest build; offline, the cached page), everything else comes
// from the precache.
//
// Every response it serves carries the security headers (web/security-headers.json), so
// a host that sets no headers (GitHub Pages) still gets them from the second load on;
// cached responses keep the server's own headers too (COOP/COEP stay offline).
/// <reference lib="webworker" />
import { clientsClaim } from 'workbox-core';
import { addPlugins, cleanupOutdatedCaches, matchPrecache, precacheAndRoute } from 'workbox-precaching';
import { NavigationRoute, registerRoute } from 'workbox-routing';
import headers from '../security-headers.json';

declare const self: ServiceWorkerGlobalScope & { __WB_MANIFEST: (string | { url: string; revision: string | null })[] };

/** `response` with the security headers set (opaque and redirect responses pass as they are). */
function withSecurityHeaders(response: Response): Response {
  if (response.type !== 'basic' && response.type !== 'default') return response;
  const h = new Headers(response.headers);
  for (const [name, value] of Object.entries(headers.security)) h.set(name, value);
  return new Response(response.body, { status: response.status, statusText: response.statusText, headers: h });
}

// Pages first (routes match in the order registered): network-first, `?session=…` and
// other queries load the same page.
registerRoute(
  new NavigationRoute(async ({ request, url }) => {
    try {
      return withSecurityHeaders(await fetch(request));
    } catch {
      const page = url.pathname.endsWith('/viewer.html') ? 'viewer.html' : 'index.html';
      return withSecurityHeaders((await matchPrecache(page)) ?? Response.error());
    }
  }),
);
addPlugins([{ handlerWillRespond: async ({ response }) => withSecurityHeaders(response) }]);
precacheAndRoute(self.__WB_MANIFEST);
cleanupOutdatedCaches();
void self.skipWaiting();
clientsClaim();
