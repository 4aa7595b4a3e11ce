import { createHash } from 'node:crypto';
import { readdirSync, readFileSync, statSync, writeFileSync } from 'node:fs';
import { join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { defineConfig, type Plugin } from 'vite';

/** Every file under `dir`, as paths relative to it with `/` separators. */
function filesUnder(dir: string): string[] {
  return readdirSync(dir).flatMap((name) => {
    const path = join(dir, name);
    return statSync(path).isDirectory() ? filesUnder(path).map((f) => `${name}/${f}`) : [name];
  });
}

/** Writes dist/sw.js from web/sw.js with the list of every built file to precache and a
 * hash of their contents (a new build is a new cache). Docs and licences stay out. */
function serviceWorker(): Plugin {
  let outDir = '';
  return {
    name: 'uip-service-worker',
    apply: 'build',
    configResolved(config) {
      outDir = resolve(config.root, config.build.outDir);
    },
    closeBundle() {
      const files = filesUnder(outDir)
        .filter((f) => f !== 'sw.js' && !/\.(md|map)$/.test(f))
        .sort();
      const hash = createHash('sha256');
      for (const f of files) hash.update(f).update(readFileSync(join(outDir, f)));
      const template = readFileSync(fileURLToPath(new URL('web/sw.js', import.meta.url)), 'utf8');
      const precache = ['./', ...files.filter((f) => f !== 'index.html')];
      const sw = template.replace('__UIP_BUILD__', hash.digest('hex').slice(0, 16)).replace('__UIP_PRECACHE__', JSON.stringify(precache, null, 1));
      writeFileSync(join(outDir, 'sw.js'), sw);
    },
  };
}

// Cross-origin isolation lets onnxruntime-web and the wasm core use threads
// (SharedArrayBuffer); every asset is served from this origin, so require-corp costs
// nothing.
const isolation = {
  'Cross-Origin-Opener-Policy': 'same-origin',
  'Cross-Origin-Embedder-Policy': 'require-corp',
};

export default defineConfig({
  root: 'web',
  publicDir: '../public',
  build: {
    outDir: 'dist',
    emptyOutDir: true,
    target: 'es2022',
    // The viewer page bundles three.js (~640 kB minified, 160 kB gzipped) on its own.
    chunkSizeWarningLimit: 800,
    // Every bundled dependency's licence text (three.js, onnxruntime-web, meshoptimizer,
    // uPlot, fflate: MIT), served beside the app: their notices must travel with the code.
    license: { fileName: 'licenses.md' },
    // Two pages: the app and the avatar viewer (docs/viewer.md).
    rollupOptions: {
      input: {
        main: fileURLToPath(new URL('web/index.html', import.meta.url)),
        viewer: fileURLToPath(new URL('web/viewer.html', import.meta.url)),
      },
    },
  },
  worker: { format: 'es' },
  plugins: [serviceWorker()],
  server: { headers: isolation },
  preview: { headers: isolation },
});
