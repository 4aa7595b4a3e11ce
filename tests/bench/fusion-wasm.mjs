// Times the fusion benchmark workload (the same as `uip bench`) on the wasm build
// under Node: `node tests/bench/fusion-wasm.mjs [seconds] [repeat] [pairs|body]`.
// Prints one JSON line: {"target":"wasm", distance_filter, frames, seconds, frames_per_s}.
import { readFileSync } from 'node:fs';
import { performance } from 'node:perf_hooks';
import init, { benchWorkload, benchRun } from '../../web/src/wasm/pkg/uip_wasm.js';

const seconds = Number(process.argv[2] ?? 60);
const repeat = Number(process.argv[3] ?? 5);
const distanceFilter = process.argv[4] ?? 'pairs';
await init({ module_or_path: readFileSync(new URL('../../web/src/wasm/pkg/uip_wasm_bg.wasm', import.meta.url)) });
const workload = benchWorkload(seconds);
let best = Infinity;
let frames = 0;
for (let i = 0; i < repeat; i++) {
  const t0 = performance.now();
  frames = benchRun(workload, distanceFilter);
  best = Math.min(best, (performance.now() - t0) / 1000);
}
if (frames === 0) throw new Error('the wasm pipeline produced no frames');
console.log(JSON.stringify({ target: 'wasm', distance_filter: distanceFilter, frames, seconds: best, frames_per_s: frames / best, notifications: workload.length }));
