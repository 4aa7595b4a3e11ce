#!/usr/bin/env bash
# Writes train/constraints.txt: the exact version of every Python package, transitive ones
# included, that train/requirements-app.txt and train/requirements-test.txt resolve to here.
# scripts/setup.sh installs with `-c train/constraints.txt`, so `npm start`, `npm test` and
# CI get these versions. Run it after changing a requirements file:
#
#   bash scripts/lock-python.sh             # keeps the pins already there, resolves new packages
#   bash scripts/lock-python.sh --upgrade   # resolves everything afresh (newest that fits)
#
# It uses pip's resolver in a dry run (`--report`), which reads package metadata only:
# nothing is installed and no large wheel (PyTorch) is downloaded.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
out=train/constraints.txt
[ -x .venv/bin/python ] || { echo "no .venv: run bash scripts/setup.sh test first" >&2; exit 1; }
keep=()
[ "${1:-}" = --upgrade ] || { [ -f "$out" ] && keep=(-c "$out"); }
report=$(mktemp)
trap 'rm -f "$report"' EXIT
.venv/bin/python -m pip install -q --dry-run --ignore-installed --report "$report" \
  pip -r train/requirements-app.txt -r train/requirements-test.txt "${keep[@]}"
.venv/bin/python - "$report" "$out" <<'EOF'
import json, platform, re, sys

report, out = sys.argv[1], sys.argv[2]
canonical = lambda name: re.sub(r"[-_.]+", "-", name).lower()  # PEP 503, as pip compares names
pins = sorted((canonical(p["metadata"]["name"]), p["metadata"]["version"]) for p in json.load(open(report))["install"])
with open(out, "w") as f:
    f.write("# Exact versions for train/requirements-app.txt and train/requirements-test.txt, transitive\n"
            f"# ones included, as resolved on {platform.system()} {platform.machine()}, CPython "
            f"{'.'.join(platform.python_version_tuple()[:2])}.\n"
            "# Written by `bash scripts/lock-python.sh`; do not edit by hand.\n")
    f.writelines(f"{name}=={version}\n" for name, version in pins)
print(f"{out}: {len(pins)} packages")
EOF
