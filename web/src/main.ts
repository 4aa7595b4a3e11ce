// Entry point: the app shell. The wasm core runs in the pipeline worker, started by the
// first source (see features/README.md).
import './app/app.css';
import { startApp } from './app/app';

const root = document.getElementById('app');
if (!root) throw new Error('index.html has no #app element');
const app = startApp(root);

// Offline use (docs/web.md): the service worker precaches the whole build. Only in a
// build: the dev server's modules are not a fixed list. Registered 5 s after the first
// pose is on its way (at once without the demo): installing fetches and stores every file
// (26 MB); during a cold load that doubled the bytes before the first pose, and right at
// the first pose it took the CPU the avatar's first seconds need on a 2-core laptop.
if (import.meta.env.PROD && 'serviceWorker' in navigator) {
  const register = () =>
    navigator.serviceWorker.register(new URL('sw.js', new URL(import.meta.env.BASE_URL, location.href))).catch((e: unknown) => {
      console.warn('service worker not registered:', e);
    });
  void app.firstPose.then(() => {
    if (app.demo) setTimeout(() => void register(), 5_000);
    else void register();
  });
}
