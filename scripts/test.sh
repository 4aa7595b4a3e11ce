#!/usr/bin/env bash
# `npm test`: every suite — Rust (core and firmware build), Python, TypeScript/wasm, and
# the browser. Runs them all, then prints one summary line per suite and exits non-zero
# if any failed.
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
export UIP_SHARED=${UIP_SHARED:-$(cd "$root/.." && pwd)/shared}

bash scripts/setup.sh test || exit 1

declare -a names=() results=()
run() {
  local name=$1; shift
  printf '\n\033[1;34m[test] %s\033[0m\n' "$name"
  local t0=$SECONDS
  if "$@"; then results+=("ok"); else results+=("FAILED"); fi
  names+=("$name ($((SECONDS - t0)) s)")
}

rust_core() { (cd core-rs && cargo test --workspace --quiet); }
rust_release() { (cd core-rs && cargo build --release --quiet -p uip-cli); }
wasm() { bash scripts/build.sh wasm; }
py_binding() {
  [ -f core-rs/crates/uip-py/pyproject.toml ] || return 0
  (. .venv/bin/activate && cd core-rs/crates/uip-py && maturin develop --release --quiet)
}
pytest_suite() {
  local dirs=()
  for d in tests/python train/tests; do [ -d "$d" ] && dirs+=("$d"); done
  .venv/bin/python -m pytest -q "${dirs[@]}"
  local rc=$?
  [ $rc -eq 5 ] && { echo "pytest: no tests collected"; return 1; }
  return $rc
}
# The generated frame layout has literal types: a core whose layout no longer fits the
# TypeScript fails here, before any test runs it.
typecheck() { npx tsc --noEmit; }
vitest_suite() { npx vitest run; }
browser_suite() {
  local files=(tests/browser/*.test.mjs)
  [ -e "${files[0]}" ] || return 0
  npx vite build --logLevel warn && node --test --test-concurrency=1 "${files[@]}"
}
firmware_build() {
  [ -f firmware/Cargo.toml ] || return 0
  (cd firmware && LIBCLANG_PATH=${LIBCLANG_PATH:-/usr/lib/llvm-14/lib} cargo build --release --quiet) \
    && bash firmware/scripts/size.sh
}

run "rust: core-rs workspace" rust_core
run "rust: uip CLI (release)" rust_release
run "wasm: bind for browser and node" wasm
run "python: uip-py binding" py_binding
run "python: pytest" pytest_suite
run "ts: typecheck" typecheck
run "ts: vitest" vitest_suite
run "browser: chromium" browser_suite
run "firmware: build and size" firmware_build

printf '\n\033[1m%-45s %s\033[0m\n' "suite" "result"
failed=0
for i in "${!names[@]}"; do
  printf '%-45s %s\n' "${names[$i]}" "${results[$i]}"
  [ "${results[$i]}" = ok ] || failed=$((failed + 1))
done
echo "suites: $(( ${#names[@]} - failed )) passed, $failed failed"
[ $failed -eq 0 ]
