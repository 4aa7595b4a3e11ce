import { readdirSync, readFileSync, statSync, writeFileSync } from 'node:fs';
import { join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { brotliCompressSync, constants as zlib, gzipSync } from 'node:zlib';
import { defineConfig, type Plugin } from 'vite';
import { VitePWA } from 'vite-plugin-pwa';
import headers from './web/security-headers.json' with { type: 'json' };

/** The CSP as a <meta> in the built pages as well, for a visitor's first load on a host
 * that sets no headers (later loads get it from the service worker). `frame-ancestors`
 * is left out: browsers ignore it in a <meta> (and say so in the console). */
function cspMeta(): Plugin {
  const csp = headers.security['Content-Security-Policy']
    .split(';')
    .map((d) => d.trim())
    .filter((d) => !d.startsWith('frame-ancestors'))
    .join('; ');
  return {
    name: 'uip-csp-meta',
    apply: 'build',
    transformIndexHtml: () => [{ tag: 'meta', attrs: { 'http-equiv': 'Content-Security-Policy', content: csp }, injectTo: 'head-prepend' }],
  };
}

/** Every file under `dir`, as paths relative to it with `/` separators. */
function filesUnder(dir: string): string[] {
  return readdirSync(dir).flatMap((name) => {
    const path = join(dir, name);
    return statSync(path).isDirectory() ? filesUnder(path).map((f) => `${name}/${f}`) : [name];
  });
}

/** File types worth compressing (the demo stream is gzip already; PNGs are compressed). */
const COMPRESSIBLE = /\.(js|mjs|css|html|wasm|json|onnx|glb|f32|webmanifest|svg|txt)$/;

/** Writes `X.br` and `X.gz` next to every compressible built file over 1 KiB, for hosts
 * that serve precompressed files (nginx `gzip_static`, Caddy `precompressed`): a visitor's
 * first load is mostly onnxruntime's wasm and the pose model (docs/deploy.md). */
function precompress(): Plugin {
  let outDir = '';
  return {
    name: 'uip-precompress',
    apply: 'build',
    configResolved(config) {
      outDir = resolve(config.root, config.build.outDir);
    },
    closeBundle: {
      order: 'post',
      handler() {
        for (const f of filesUnder(outDir).filter((f) => COMPRESSIBLE.test(f))) {
          const bytes = readFileSync(join(outDir, f));
          if (bytes.length < 1024) continue;
          // Quality 9, not 11: the 15 MB onnxruntime wasm then compresses in seconds on 2 cores.
          writeFileSync(join(outDir, `${f}.br`), brotliCompressSync(bytes, { params: { [zlib.BROTLI_PARAM_QUALITY]: 9, [zlib.BROTLI_PARAM_SIZE_HINT]: bytes.length } }));
          writeFileSync(join(outDir, `${f}.gz`), gzipSync(bytes, { level: 9 }));
        }
      },
    },
  };
}

// Headers (web/security-headers.json, the one list; docs/deploy.md has them for every
// host). Cross-origin isolation (COOP/COEP) makes SharedArrayBuffer and memory
// measurement available; every asset is served from this origin, so require-corp costs
// nothing, and the app runs without it too. The security headers (CSP, nosniff,
// referrer, framing) go on the built app; the dev server leaves the CSP out, as its
// hot reload injects inline styles.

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
  plugins: [
    cspMeta(),
    precompress(),
    // The service worker: Workbox through vite-plugin-pwa, our own worker code
    // (web/src/sw.ts) with the build's precache manifest injected. The web manifest is
    // ours (public/manifest.webmanifest) and main.ts registers the worker.
    VitePWA({
      strategies: 'injectManifest',
      srcDir: 'src',
      filename: 'sw.ts',
      injectRegister: false,
      manifest: false,
      injectManifest: {
        // Everything the app may need offline; docs, licences and source maps stay out.
        globPatterns: ['**/*'],
        globIgnores: ['**/*.md', '**/*.map', 'sw.js', '_headers', '**/*.br', '**/*.{js,mjs,css,html,wasm,json,onnx,glb,f32,webmanifest,svg,txt}.gz'],
        // The pose model and onnxruntime's wasm are megabytes each.
        maximumFileSizeToCacheInBytes: 64 * 1024 * 1024,
      },
    }),
  ],
  server: { headers: headers.isolation },
  preview: { headers: { ...headers.isolation, ...headers.security } },
});
