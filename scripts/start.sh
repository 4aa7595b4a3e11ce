#!/usr/bin/env bash
# `npm start`: install what is missing, build, and serve the app with its built-in demo.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash scripts/setup.sh app
bash scripts/build.sh
port=${PORT:-5173}
# vite preview serves web/dist with the headers of web/security-headers.json (CSP and
# the other security headers, COOP/COEP; docs/deploy.md) and prints the local URL.
exec npx vite preview --port "$port" --strictPort --host "${HOST:-127.0.0.1}"
