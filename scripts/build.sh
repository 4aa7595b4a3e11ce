#!/usr/bin/env bash
# Builds what the app serves: the wasm core (bound for the browser) and the web bundle.
# `build.sh wasm` stops after the wasm core and the layout module generated from it
# (tests use them without bundling).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
what=${1:-all}

log() { printf '\033[1;34m[build]\033[0m %s\n' "$*"; }

log "wasm core"
(cd core-rs && cargo build -q --release -p uip-wasm --target wasm32-unknown-unknown)
wasm=core-rs/target/wasm32-unknown-unknown/release/uip_wasm.wasm
out=web/src/wasm/pkg
if [ ! -f "$out/uip_wasm_bg.wasm" ] || [ "$wasm" -nt "$out/uip_wasm_bg.wasm" ]; then
  # --target web: an ES module whose init takes a URL or bytes, usable from the
  # pipeline worker and from Node tests alike.
  wasm-bindgen --target web --out-dir "$out" "$wasm"
fi
# The TypeScript frame layout (web/src/generated/layout.ts) from the core just built.
node scripts/gen-layout.mjs

[ "$what" = wasm ] && exit 0

log "web bundle"
npx vite build --logLevel warn
