"""torchrun on CPU (gloo, two ranks): the same losses as one process training the same
global batch, and a rank killed mid-run resumes, with every rank, from the last checkpoint.

Data: the synthetic code-path fixture; a tiny model, 40 steps (~1 min on 2 cores, most of
it Python processes importing torch).

Two ranks sum their gradients in another order than one process does, so the runs part
by float32 rounding (1e-7 at step 1) and Adam, which normalises every gradient, lets that
grow: ~1e-5 after 10 steps, up to 1e-4 by step 50 in this tiny run. The comparison with
one process is over the first FEW steps; a resumed run must match the uninterrupted
two-rank run at every step."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from train import train
from train.tests.synthetic import write_synthetic_split

REPO = Path(__file__).resolve().parents[2]
STEPS = 40
FEW = 10  # steps compared with the single-process run
ARGS = ["--hidden=32", "--gcn_hidden=16", "--gcn_blocks=1", "--seq_len=48", "--batch_size=4", "--log_interval=1",
        "--val_fraction=0.3", "--eval_windows=4", "--dropout=0.0", "--models=uip", "--epochs=1",
        f"--steps_per_epoch={STEPS}", "--eval_interval=5", "--device=cpu"]
REL_TOL = 1e-4  # two ranks against one process
RESUME_TOL = 1e-6  # a resumed two-rank run against an uninterrupted one: the same arithmetic

pytestmark = pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="finds the rank to kill in /proc")


def step_losses(run_dir: Path) -> dict[int, float]:
    """Loss of each step in log.jsonl; a step logged twice (before a crash and after the
    resume) keeps its last value."""
    out = {}
    for line in (run_dir / "log.jsonl").read_text().splitlines():
        r = json.loads(line)
        if "loss" in r:
            out[r["step"]] = r["loss"]
    return out


def torchrun(args: list[str], log: Path) -> subprocess.Popen:
    """torchrun with two CPU ranks, its output (and the workers') to `log`: a pipe nobody
    reads while the test polls would fill and block the workers."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2", "--max-restarts=1",
           "-m", "train.train", *args]
    return subprocess.Popen(cmd, cwd=REPO, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT)


def finish(proc: subprocess.Popen, log: Path) -> str:
    try:
        proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()  # never leave a hung torchrun behind
    return log.read_text()


def worker_pid(agent: int, rank: int) -> int | None:
    """The torchrun worker of `rank` (a child of the agent process with RANK in its environment)."""
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            if ppid == agent and f"RANK={rank}".encode() in (d / "environ").read_bytes().split(b"\0"):
                return int(d.name)
        except (OSError, ValueError, IndexError):
            continue
    return None


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The data and one single-process run (no torchrun) of the same configuration."""
    root = tmp_path_factory.mktemp("ddp")
    data = write_synthetic_split(root / "train", clips=4, frames=300, seed=5)
    common = ARGS + [f"--data_dir={data}", f"--out_dir={root / 'runs'}"]
    (run_dir,) = train.main(common + ["--name=single"])
    return common, step_losses(run_dir), root


def relative_differences(got: dict[int, float], want: dict[int, float]) -> dict[int, float]:
    assert sorted(got) == sorted(want) == list(range(1, STEPS + 1))
    return {s: abs(got[s] - want[s]) / abs(want[s]) for s in want}


@pytest.fixture(scope="module")
def two_ranks(reference):
    """The same configuration under torchrun, two ranks of half the batch each."""
    common, _, root = reference
    log = root / "two_ranks.log"
    proc = torchrun(common + ["--name=two_ranks"], log)
    out = finish(proc, log)
    assert proc.returncode == 0, out
    return root / "runs" / "two_ranks" / "uip", out


def test_two_ranks_train_the_single_process_batches(reference, two_ranks):
    _, want, _ = reference
    run_dir, out = two_ranks
    assert "2 ranks of 2 windows" in out, out
    diff = relative_differences(step_losses(run_dir), want)
    few = max(diff[s] for s in range(1, FEW + 1))
    print(f"two ranks vs one process, largest relative loss difference: steps 1-{FEW} {few:.1e}, "
          f"steps 1-{STEPS} {max(diff.values()):.1e}")
    assert few < REL_TOL, diff
    ck = torch.load(run_dir / "ckpt.pt", weights_only=False)
    assert ck["step"] == STEPS and ck["world_size"] == 2
    assert not any(k.startswith("module.") for k in ck["model"])  # loads without DDP (export, evaluate)


def test_a_killed_rank_resumes_from_the_last_checkpoint(reference, two_ranks):
    common, _, root = reference
    want = step_losses(two_ranks[0])
    run_dir = root / "runs" / "killed" / "uip"
    log = root / "killed.log"
    proc = torchrun(common + ["--name=killed"], log)
    killed_at, deadline = None, time.time() + 300
    while killed_at is None and proc.poll() is None and time.time() < deadline:
        logged = step_losses(run_dir) if (run_dir / "log.jsonl").is_file() else {}
        if max(logged, default=0) >= 12:  # past the checkpoints of steps 5 and 10
            pid = worker_pid(proc.pid, rank=1)
            if pid is not None:
                os.kill(pid, signal.SIGKILL)
                killed_at = max(logged)
        time.sleep(0.01)
    out = finish(proc, log)
    assert killed_at is not None, "the run ended before a rank could be killed:\n" + out
    assert proc.returncode == 0, out
    resumed = [int(line.split("resuming from step ")[1].split()[0]) for line in out.splitlines() if "resuming from step" in line]
    print(f"rank 1 killed after step {killed_at}; resumed from step {resumed}")
    assert len(resumed) == 1 and 10 <= resumed[0] <= killed_at and resumed[0] % 5 == 0, out
    assert torch.load(run_dir / "ckpt.pt", weights_only=False)["step"] == STEPS
    # The resumed ranks draw the windows the uninterrupted ones would have: the same losses.
    diff = relative_differences(step_losses(run_dir), want)
    print(f"killed and resumed vs uninterrupted, largest relative loss difference: {max(diff.values()):.1e}")
    assert max(diff.values()) < RESUME_TOL, diff
