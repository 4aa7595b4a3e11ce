// Entry point: the app shell. The wasm core runs in the pipeline worker, started by the
// first source (see features/README.md).
import './app/app.css';
import { startApp } from './app/app';

const root = document.getElementById('app');
if (!root) throw new Error('index.html has no #app element');
const app = startApp(root);

// Offline use (docs/web.md): the service worker precaches the whole build. Only in a
// build: the dev server's modules are not a fixed list. Registered once the first pose is
// on its way (or after 10 s): precaching fetches every file, and on a cold visit doing it
// alongside the first load doubled the bytes before the first pose (docs/deploy.md).
if (import.meta.env.PROD && 'serviceWorker' in navigator) {
  void Promise.race([app.firstPose, new Promise((r) => setTimeout(r, 10_000))]).then(() =>
    navigator.serviceWorker.register(new URL('sw.js', new URL(import.meta.env.BASE_URL, location.href))).catch((e: unknown) => {
      console.warn('service worker not registered:', e);
    }),
  );
}
