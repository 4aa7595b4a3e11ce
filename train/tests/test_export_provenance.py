"""train.export records the commit it exported from and refuses a dirty tree unless told
(`--allow-dirty`, which marks the sidecar's `git` as `-dirty`). A real git repository in a
temporary directory stands in for the checkout."""

import json
import subprocess
from dataclasses import asdict
from pathlib import Path

import pytest
import torch

from train import export
from train.tests.conftest import tiny_model


def git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=repo, capture_output=True, text=True, check=True).stdout.strip()


@pytest.fixture
def repo(tmp_path: Path) -> Path:
    """A clean checkout with one commit; ignores run/ as the real repository ignores train/runs."""
    r = tmp_path / "repo"
    r.mkdir()
    git(r, "init", "-q")
    git(r, "config", "user.email", "test@example.invalid")
    git(r, "config", "user.name", "test")
    (r / "model.py").write_text("WIDTH = 32\n")
    (r / ".gitignore").write_text("run/\n")
    git(r, "add", ".")
    git(r, "-c", "commit.gpgsign=false", "commit", "-q", "-m", "first")
    return r


def test_clean_tree_records_head(repo):
    assert export.provenance(repo) == git(repo, "rev-parse", "HEAD")


def test_dirty_tree_is_refused_naming_the_files(repo):
    head = git(repo, "rev-parse", "HEAD")
    (repo / "model.py").write_text("WIDTH = 64\n")  # a tracked change
    (repo / "scratch.py").write_text("x = 1\n")  # an untracked file an export could import
    (repo / "run").mkdir()
    (repo / "run" / "best.pt").write_text("ignored\n")  # ignored: not dirt
    with pytest.raises(SystemExit, match="uncommitted changes") as e:
        export.provenance(repo)
    msg = str(e.value)
    assert "model.py" in msg and "scratch.py" in msg and "best.pt" not in msg and "--allow-dirty" in msg
    assert export.provenance(repo, allow_dirty=True) == f"{head}-dirty"


def test_outside_git_is_refused_unless_allowed(tmp_path):
    with pytest.raises(SystemExit, match="cannot read the git commit"):
        export.provenance(tmp_path)
    assert export.provenance(tmp_path, allow_dirty=True) == "unknown-dirty"


def test_main_refuses_before_writing_and_records_the_commit(repo, monkeypatch):
    """The CLI end to end on a tiny checkpoint: nothing is written from a dirty tree; with
    --allow-dirty the sidecar records HEAD as -dirty (a clean tree's HEAD as it is:
    test_clean_tree_records_head), and the checkpoint's training commit stays in `train.git`."""
    model = tiny_model("imu_only")
    run = repo / "run"
    (run / "imu_only").mkdir(parents=True)
    torch.save({"model": model.state_dict(), "model_args": asdict(model.cfg), "step": 3, "best_val_loss": 1.0,
                "config": {"data_dir": "train/data/train"}, "git": "0123abc"}, run / "imu_only" / "best.pt")
    monkeypatch.setattr(export, "REPO", repo)
    head = git(repo, "rev-parse", "HEAD")
    out = repo / "run" / "onnx"
    args = ["--runs", str(run), "--models", "imu_only", "--out", str(out), "--check-shards", str(repo / "no-shards")]

    (repo / "model.py").write_text("WIDTH = 64\n")
    with pytest.raises(SystemExit, match="model.py"):
        export.main(args)
    assert not out.exists()

    with pytest.raises(SystemExit, match="distance filter"):  # no shards to say which filter made the data
        export.main(args + ["--allow-dirty"])
    export.main(args + ["--allow-dirty", "--distance-filter", "pairs"])
    side = json.loads((out / "imu_only.json").read_text())
    assert side["git"] == f"{head}-dirty" and side["train"]["git"] == "0123abc"
    assert side["distance_filter"] == "pairs"
    data = repo / "train/data/train"  # shards whose builder used the body filter: the sidecar says so
    data.mkdir(parents=True)
    (data / "meta.json").write_text(json.dumps({"clips": [], "builder": {"git": None, "config": {"distance_filter": "body"}}}))
    export.main(args + ["--allow-dirty"])
    assert json.loads((out / "imu_only.json").read_text())["distance_filter"] == "body"
