#!/usr/bin/env bash
# Installs whatever is missing for the app (`setup.sh app`) or for the full test
# suite (`setup.sh test`). Idempotent: each step checks first and returns at once when
# its tool is already there, so a warm `npm start` / `npm test` does not wait here.
set -euo pipefail
level=${1:-app}
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

log() { printf '\033[1;34m[setup]\033[0m %s\n' "$*"; }

# --- Rust ------------------------------------------------------------------------
if ! command -v cargo >/dev/null; then
  echo "cargo not found: install Rust from rustup (https://rustup.rs) first" >&2
  exit 1
fi
want_targets=(wasm32-unknown-unknown)
[ "$level" = test ] && want_targets+=(thumbv7em-none-eabihf)
installed_targets=$(rustup target list --installed 2>/dev/null || true)
for t in "${want_targets[@]}"; do
  grep -qx "$t" <<<"$installed_targets" || { log "rustup target add $t"; rustup target add "$t"; }
done

# wasm-bindgen-cli must match the wasm-bindgen crate exactly (pinned in
# core-rs/Cargo.toml); a mismatch fails at bind time with a confusing schema error.
wb_version=$(sed -n 's/^wasm-bindgen = "=\(.*\)"/\1/p' core-rs/Cargo.toml)
if [ "$(wasm-bindgen --version 2>/dev/null | awk '{print $2}')" != "$wb_version" ]; then
  log "cargo install wasm-bindgen-cli $wb_version (one-off, ~4 min)"
  cargo install wasm-bindgen-cli --version "$wb_version"
fi

# --- Node packages -----------------------------------------------------------------
if [ ! -d node_modules ] || [ package.json -nt node_modules/.package-lock.json ] \
   || { [ -f package-lock.json ] && [ package-lock.json -nt node_modules/.package-lock.json ]; }; then
  log "npm install"
  # onnxruntime-node (pulled in by nothing of ours, but guard anyway) would try to
  # download a binary; the browser runtime is all we use.
  ONNXRUNTIME_NODE_INSTALL=skip npm install --no-audit --no-fund
fi

# --- Python environment (.venv at the root) ------------------------------------------
# The app needs none of it; the test suite and training do. `app` still creates the
# venv with numpy so `uip-py` can be built, without PyTorch. Versions are pinned by
# train/constraints.txt (regenerate: bash scripts/lock-python.sh); a requirement it does
# not list yet installs unpinned. The stamp holds a hash of the requirements and the
# pins, so a change to either installs again.
py_stamp=.venv/.uip-$level
req=train/requirements-$level.txt
constraints=train/constraints.txt
if [ ! -x .venv/bin/python ]; then
  log "python3 -m venv .venv"
  python3 -m venv .venv
fi
if [ -f "$req" ]; then
  pin=()
  [ -f "$constraints" ] && pin=(-c "$constraints")
  py_want=$(cat "$req" "${pin[@]:1}" | sha256sum | cut -d' ' -f1)  # requirements + pins
  if [ "$(cat "$py_stamp" 2>/dev/null || true)" != "$py_want" ]; then
    # PyPI's torch wheel is a CUDA build: about 6 GB once installed. pip's wheel cache
    # would hold a second copy, so it is off; a disk that looks too small is named before
    # pip's own OSError half way through.
    need_mb=500
    if [ "$level" = test ] && ! compgen -G ".venv/lib/python3*/site-packages/torch" >/dev/null; then
      need_mb=9000
    fi
    free_mb=$(df -Pm .venv | awk 'NR==2 {print $4}')
    if [ "${free_mb:-0}" -lt "$need_mb" ]; then
      echo "setup: warning: $req needs about $need_mb MB free beside .venv; $free_mb MB is" >&2
    fi
    log "pip install -r $req ${pin[*]}"
    .venv/bin/pip install -q --no-cache-dir --upgrade pip "${pin[@]}"
    .venv/bin/pip install -q --no-cache-dir -r "$req" "${pin[@]}"
    echo "$py_want" >"$py_stamp"
  fi
fi

[ "$level" = test ] || exit 0

# --- Test-only system packages -----------------------------------------------------
# Debian's Chromium drives the browser tests (playwright-core never downloads a
# browser); libclang is needed by nrf-sdc's bindgen in the firmware build.
need_apt=()
command -v chromium >/dev/null || need_apt+=(chromium)
[ -e /usr/lib/llvm-14/lib/libclang.so.1 ] || need_apt+=(libclang1-14 libclang-common-14-dev)
if [ ${#need_apt[@]} -gt 0 ]; then
  if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    log "apt-get install ${need_apt[*]}"
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${need_apt[@]}"
  else
    echo "missing system packages: ${need_apt[*]} (install them with your package manager)" >&2
    exit 1
  fi
fi
