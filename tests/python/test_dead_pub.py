"""scripts/check-dead-pub.py: uip-fusion has no public function that only tests use."""
import importlib.util
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "check-dead-pub.py"


def run(*crates):
    return subprocess.run([sys.executable, str(SCRIPT), *crates], capture_output=True, text=True, timeout=30)


def test_uip_fusion_has_no_dead_public_function():
    result = run("uip-fusion")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "no dead public function in uip-fusion" in result.stdout


def test_the_check_finds_a_function_only_tests_call(tmp_path):
    # A crate with one used and one test-only public function, beside a caller.
    spec = importlib.util.spec_from_file_location("check_dead_pub", SCRIPT)
    checker = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(checker)
    src = tmp_path / "core-rs" / "crates" / "demo" / "src"
    src.mkdir(parents=True)
    (src / "lib.rs").write_text(
        "/// Calls [`unused`] in a doc link only.\n"
        "pub fn used() {}\n"
        "pub fn unused() { let _ = \"used() unused()\"; }\n"
        "#[cfg(test)]\nmod tests;\n"
        "#[cfg(test)]\nfn helper() { unused(); }\n"
    )
    (src / "tests.rs").write_text("fn t() { super::unused(); }\n")
    caller = tmp_path / "core-rs" / "crates" / "app" / "src"
    caller.mkdir(parents=True)
    (caller / "main.rs").write_text("fn main() { demo::used(); }\n")
    (tmp_path / "firmware").mkdir()
    dead = checker.dead_pub_fns(tmp_path, "demo")
    assert [(name, line) for name, _, line in dead] == [("unused", 3)]
