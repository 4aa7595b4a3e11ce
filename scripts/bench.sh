#!/usr/bin/env bash
# `npm run bench`: fusion throughput native vs wasm in one run, with each distance filter
# (the pair EKFs, the body EKF), figures for
# docs/results/performance.md. BENCH_BROWSER=1 adds the recordings bench in headless
# Chromium (tests/bench/recordings-browser.mjs: open and re-process a 10-minute recording).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
seconds=${BENCH_SECONDS:-60}
(cd core-rs && cargo build -q --release -p uip-cli)
bash scripts/build.sh wasm >/dev/null
for filter in pairs body; do
  native=$(core-rs/target/release/uip bench --json --seconds "$seconds" --distance-filter "$filter")
  wasm=$(node tests/bench/fusion-wasm.mjs "$seconds" 5 "$filter")
  echo "$native"
  echo "$wasm"
  node -e '
const n = JSON.parse(process.argv[1]), w = JSON.parse(process.argv[2]);
console.log(`fusion (${n.distance_filter} filter): native ${n.frames_per_s.toFixed(0)} frames/s, wasm ${w.frames_per_s.toFixed(0)} frames/s, wasm/native = ${(w.frames_per_s / n.frames_per_s).toFixed(2)}`);
' "$native" "$wasm"
done
if [ "${BENCH_BROWSER:-0}" = 1 ]; then
  npx vite build --logLevel warn
  node tests/bench/recordings-browser.mjs "${BENCH_RECORDING_MINUTES:-10}"
fi
