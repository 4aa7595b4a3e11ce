#!/usr/bin/env python3
"""Lists the dead public functions of a Rust crate: a `pub fn` whose name no non-test
code of the repository mentions apart from its definitions.

    python3 scripts/check-dead-pub.py                # uip-fusion
    python3 scripts/check-dead-pub.py uip-proto uip-node

Non-test code is every `.rs` file under `core-rs/crates/*/` and `firmware/` except
`target/` folders, `tests/` folders, the files that a `#[cfg(test)] mod name;` pulls in,
and the items marked `#[cfg(test)]` or `#[cfg(any(test, feature = "test-support"))]`
(compiled only for tests). Comments, string and char literals are removed
before reading, so a doc link or a message does not count as a use.

The check goes by name, not by type: a dead `pub fn new` is hidden by any other `new` in
the repository. It can miss dead functions, but what it lists is dead. Exit status 1
when it lists any. Written by hand: no Rust tool answers "used outside tests anywhere in
this repository" across crates and the firmware (rustc's dead-code lint stops at `pub`).
"""
from __future__ import annotations

import re
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ROOTS = ["core-rs/crates", "firmware"]

# Block comments, line comments (doc comments too), string literals (raw ones first),
# char literals; a lifetime such as 'a has no closing quote and is left alone.
LEXEMES = re.compile(
    r'/\*.*?\*/|//[^\n]*|r(#*)".*?"\1|b?"(?:\\.|[^"\\])*"|b?\'(?:\\.|[^\'\\])\'',
    re.DOTALL,
)
# Items that only build for tests: in-crate ones, and the test-support API that a crate
# gives its integration tests (read as `#[cfg(test)]` before literals are stripped).
TEST_SUPPORT = re.compile(r'#\[cfg\(any\(\s*test\s*,\s*feature\s*=\s*"test-support"\s*\)\)\]')
CFG_TEST = re.compile(r"#\[cfg\(test\)\]")
TEST_MOD_DECL = re.compile(CFG_TEST.pattern + r"\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+(\w+)\s*;")
PUB_FN = re.compile(r"\bpub\s+(?:const\s+)?(?:async\s+)?(?:unsafe\s+)?(?:extern\s+)?fn\s+(\w+)")
FN_DEF = re.compile(r"\bfn\s+(\w+)")
IDENT = re.compile(r"\b[A-Za-z_]\w*\b")


def strip_lexemes(src: str) -> str:
    """Source without comments and literals; newlines kept so line numbers hold."""
    return LEXEMES.sub(lambda m: " " + "\n" * m.group(0).count("\n"), src)


def strip_cfg_test(src: str) -> str:
    """Source without the items that follow `#[cfg(test)]` (a `mod x;` or a braced item)."""
    out, pos = [], 0
    for m in CFG_TEST.finditer(src):
        if m.start() < pos:
            continue  # inside an item already removed
        out.append(src[pos:m.start()])
        i = m.end()
        while i < len(src) and src[i] not in "{;":
            i += 1
        if i < len(src) and src[i] == "{":
            depth = 0
            while i < len(src):
                depth += {"{": 1, "}": -1}.get(src[i], 0)
                if depth == 0:
                    break
                i += 1
        removed = src[m.start():i + 1]
        out.append("\n" * removed.count("\n"))
        pos = i + 1
    out.append(src[pos:])
    return "".join(out)


def test_module_files(path: Path, src: str) -> set[Path]:
    """Files of the modules that `path` declares under `#[cfg(test)]`."""
    here = path.parent if path.name in ("mod.rs", "lib.rs", "main.rs") else path.with_suffix("")
    files = set()
    for name in TEST_MOD_DECL.findall(src):
        files |= {here / f"{name}.rs", here / name / "mod.rs"}
    return files


def sources(repo: Path) -> dict[Path, str]:
    """Non-test Rust sources, stripped, by path."""
    raw = {}
    for root in ROOTS:
        for path in (repo / root).rglob("*.rs"):
            parts = path.relative_to(repo).parts
            if "target" in parts or "tests" in parts:
                continue
            src = TEST_SUPPORT.sub("#[cfg(test)]", path.read_text(encoding="utf-8"))
            raw[path] = strip_lexemes(src)
    test_files = set()
    for path, src in raw.items():
        test_files |= test_module_files(path, src)
    return {p: strip_cfg_test(s) for p, s in raw.items() if p not in test_files}


def dead_pub_fns(repo: Path, crate: str) -> list[tuple[str, Path, int]]:
    """(name, file, line) of each public function of `crate` that only its definitions name."""
    texts = sources(repo)
    mentions, definitions = Counter(), Counter()
    for src in texts.values():
        mentions.update(IDENT.findall(src))
        definitions.update(FN_DEF.findall(src))
    crate_src = repo / "core-rs" / "crates" / crate / "src"
    dead = []
    for path, src in sorted(texts.items()):
        if crate_src not in path.parents:
            continue
        for m in PUB_FN.finditer(src):
            name = m.group(1)
            if mentions[name] - definitions[name] <= 0:
                dead.append((name, path.relative_to(repo), src.count("\n", 0, m.start()) + 1))
    return dead


def main(argv: list[str]) -> int:
    crates = argv or ["uip-fusion"]
    found = 0
    for crate in crates:
        if not (REPO / "core-rs" / "crates" / crate / "src").is_dir():
            print(f"no crate {crate} under core-rs/crates", file=sys.stderr)
            return 2
        for name, path, line in dead_pub_fns(REPO, crate):
            print(f"{path}:{line}: pub fn {name} is used by no non-test code")
            found += 1
    if found == 0:
        print(f"no dead public function in {', '.join(crates)}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
