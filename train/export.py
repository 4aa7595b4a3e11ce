"""Exports trained pose models as streaming ONNX steps with a JSON sidecar.

    python -m train.export [--runs train/runs/full] [--models uip,imu_only,no_gcn] [--out DIR] [--allow-dirty]

Writes `<out>/<model>.onnx` and `<out>/<model>.json` (default out: `<runs>/onnx/`; ship
with `--out public/models` only when a real trained model is meant to ship). After
export, onnxruntime is checked against PyTorch on a clip of the train split.

Provenance: the sidecar's `git` is the commit the export ran from, so a shipped file can
be traced to the code that made it. A tree with uncommitted changes (tracked files, or
untracked files git does not ignore) is refused with the list of them; `--allow-dirty`
exports anyway, for experiments, and records the commit as `<sha>-dirty`. The training
commit of the checkpoint is kept as `train.git`.

ONNX step, batch 1, opset 18, any number of frames T per call: inputs `model_input`
(1, T, 87) float32 (NaN allowed in the distance slots: no measurement) and the state
tensors named in the sidecar (zeros at the start of a capture); outputs
`pose_local_wxyz` (1, T, 24, 4) local joint rotations (root: global pelvis orientation;
unobserved joints identity), `root_pos_m` (1, T, 3) integrated root position (world,
from 0 at the start), `root_delta_m` (1, T, 3) each frame's step, `contact_prob` (1, T, 2)
left/right foot, then `<state>_out` for every state, which the caller feeds back as
`<state>` on the next call. The model is causal, so calls of 1 frame (live, one per
frame) and of many (a live step's batch, re-processing a recording) give the same
poses. The exporter is torch.export's (`dynamo=True`): the TorchScript tracer froze
parts of the multi-frame graph to the traced length and diverged from PyTorch.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn

from train.body.skeleton import load_body
from train.layout import ACC, DIST, FPS, INPUT_DIM, JOINTS, ORI, PAIRS, PARENTS, REDUCED_JOINTS, SENSORS
from train.model import ModelConfig, UIPModel, rotmat_to_quat_wxyz

REPO = Path(__file__).resolve().parents[1]
OPSET = 18
OUTPUTS = ("pose_local_wxyz", "root_pos_m", "root_delta_m", "contact_prob")
LICENCE = "trained on CC BY-NC 4.0 data (Bandai Namco): non-commercial use only"


class StreamingStep(nn.Module):
    """T frames of the model with its state passed in and out as separate tensors."""

    def __init__(self, model: UIPModel):
        super().__init__()
        self.model, self.names = model, list(model.state_spec(1))

    def forward(self, model_input: torch.Tensor, states: list[torch.Tensor]):
        out, new = self.model(model_input, dict(zip(self.names, states)))  # (1, T, ...)
        quat = rotmat_to_quat_wxyz(out["rot_local"])  # (1, T, 24, 4) wxyz
        return (quat, out["root_pos"], out["root_delta"], out["contact_prob"], *[new[n] for n in self.names])


def core_layout() -> dict:
    """The Rust core's flat layouts (`uip_fusion::layout`): the sidecar copies the model
    input's from it and the app checks the model against it at load."""
    import uip_core
    layout = uip_core.layout()
    fields = {f["name"]: f for f in layout["model_input"]["fields"]}
    for name, s in (("acc_root_frame_mps2", ACC), ("ori_root_frame_rowmajor3x3", ORI), ("dist_over_head_pelvis", DIST)):
        f = fields[name]
        assert (f["offset"], f["len"]) == (s.start, s.stop - s.start), f"train.layout {name} disagrees with the core: {f}"
    assert layout["model_input"]["stride"] == INPUT_DIM
    return layout


def sidecar(model: UIPModel, extra: dict) -> dict:
    spec = model.state_spec(1)
    layout = core_layout()
    return {
        "format": "uip-pose-onnx/1",
        "model": model.kind.value,
        "fps": FPS,
        "opset": OPSET,
        "input": {"name": "model_input", "shape": [1, "frames", INPUT_DIM], "dtype": "float32",
                  "layout": [{k: f[k] for k in ("name", "offset", "len")} for f in layout["model_input"]["fields"]],
                  "source": "uip_fusion::layout (core-rs/crates/uip-fusion/src/layout.rs)",
                  "sensors": list(SENSORS), "pairs": [list(p) for p in PAIRS],
                  "missing": "NaN in a distance slot = no measurement for that pair"},
        "state": [{"name": n, "shape": list(s), "output": f"{n}_out", "init": "zeros"} for n, s in spec.items()],
        "outputs": [
            {"name": "pose_local_wxyz", "shape": [1, "frames", 24, 4], "doc": "local rotations w x y z, joint order `joints`; "
             "root = global pelvis orientation (world y up), unpredicted joints identity"},
            {"name": "root_pos_m", "shape": [1, "frames", 3], "doc": "pelvis position, world (y up), m, 0 at the first frame's start"},
            {"name": "root_delta_m", "shape": [1, "frames", 3], "doc": "each frame's root step, world, m"},
            {"name": "contact_prob", "shape": [1, "frames", 2], "doc": "left, right foot contact probability"},
        ],
        "joints": list(JOINTS), "parents": list(PARENTS), "predicted_joints": [JOINTS[j] for j in REDUCED_JOINTS],
        # where the pelvis stands at rest on the canonical body (root_pos_m starts at 0):
        # a viewer adds it so the body starts on the floor
        "pelvis_rest_m": [float(v) for v in load_body().offsets_m[0]],
        "model_args": model.cfg.__dict__,
        "params": sum(p.numel() for p in model.parameters()),
        "licence": LICENCE,
        **extra,
    }


def export_model(model: UIPModel, out_dir: Path, extra: dict | None = None) -> Path:
    """Writes <out_dir>/<kind>.onnx and .json; returns the .onnx path."""
    model = model.eval().cpu()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{model.kind.value}.onnx"
    spec = model.state_spec(1)
    args = (torch.zeros(1, 8, INPUT_DIM), [torch.zeros(s) for s in spec.values()])
    frames = torch.export.Dim("frames", min=1, max=1 << 20)
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):  # the exporter narrates each pass
        warnings.simplefilter("ignore")
        torch.onnx.export(StreamingStep(model), args, str(path), input_names=["model_input", *spec],
                          output_names=[*OUTPUTS, *[f"{n}_out" for n in spec]], opset_version=OPSET, dynamo=True,
                          dynamic_shapes=({1: frames}, [None for _ in spec]), external_data=False)
    path.with_suffix(".json").write_text(json.dumps(sidecar(model, extra or {}), indent=1))
    return path


def parity(model: UIPModel, onnx_path: Path, x: np.ndarray, chunks: tuple[int, ...] = (1, 7, 64)) -> float:
    """Max |onnxruntime - PyTorch| over every output: x (T, 87) streamed from zero state in
    calls of `chunks` frames in turn (1, 7, 64, 1, 7, ...), against PyTorch over the whole of x."""
    import onnxruntime as ort
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    step = StreamingStep(model.eval().cpu())
    names = step.names
    with torch.no_grad():
        ref = [r.numpy() for r in step(torch.from_numpy(np.asarray(x[None], np.float32)), [torch.zeros(s) for s in model.state_spec(1).values()])]
    s_o = [np.zeros(s, np.float32) for s in model.state_spec(1).values()]
    got: list[list[np.ndarray]] = [[] for _ in OUTPUTS]
    t, k = 0, 0
    while t < len(x):
        n = chunks[k % len(chunks)]
        res = sess.run(None, {"model_input": np.asarray(x[None, t:t + n], np.float32), **dict(zip(names, s_o))})
        for i in range(len(OUTPUTS)):
            got[i].append(res[i])
        s_o = res[len(OUTPUTS):]
        t, k = t + n, k + 1
    worst = max(float(np.abs(np.concatenate(g, 1) - r).max()) for g, r in zip(got, ref[:len(OUTPUTS)]))
    return max(worst, max(float(np.abs(a - b).max()) for a, b in zip(s_o, ref[len(OUTPUTS):])))


class DirtyTreeError(SystemExit):
    """The export would not be traceable to a commit (the message says why and what to do)."""


def git_status(repo: Path) -> tuple[str, list[str]]:
    """(HEAD commit, paths with uncommitted changes) of the checkout at `repo`; raises
    DirtyTreeError when it is not a git checkout."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=repo, capture_output=True, text=True, check=True).stdout
    try:
        sha = git("rev-parse", "HEAD").strip()
        status = git("status", "--porcelain", "--untracked-files=all")
    except (OSError, subprocess.CalledProcessError) as e:
        detail = getattr(e, "stderr", "") or str(e)
        raise DirtyTreeError(f"train.export: cannot read the git commit of {repo} ({detail.strip()}); "
                             "the sidecar records it. Export from a git checkout, or pass --allow-dirty") from e
    dirty = [line[3:] for line in status.splitlines() if line.strip()]  # "XY path" (a rename: "old -> new")
    return sha, dirty


def provenance(repo: Path, allow_dirty: bool = False) -> str:
    """The commit to record in the sidecar: HEAD of a clean tree; `<HEAD>-dirty` (or
    "unknown-dirty" outside git) when `allow_dirty`; otherwise a dirty tree is refused."""
    try:
        sha, dirty = git_status(repo)
    except DirtyTreeError:
        if allow_dirty:
            return "unknown-dirty"
        raise
    if not dirty:
        return sha
    if allow_dirty:
        return f"{sha}-dirty"
    shown = "\n  ".join(dirty[:20]) + (f"\n  ... and {len(dirty) - 20} more" if len(dirty) > 20 else "")
    raise DirtyTreeError(f"train.export: the git tree at {repo} has uncommitted changes, so the exported model "
                         f"could not be traced to commit {sha[:12]}:\n  {shown}\n"
                         "Commit or stash them, or pass --allow-dirty (the sidecar then records the commit as -dirty).")


def main(argv: list[str] | None = None) -> list[Path]:
    ap = argparse.ArgumentParser(description="Export pose models to ONNX (streaming step).")
    ap.add_argument("--runs", type=Path, default=REPO / "train/runs/full", help="training run dir with <model>/best.pt")
    ap.add_argument("--models", default="uip,imu_only,no_gcn")
    ap.add_argument("--out", type=Path, help="output dir (default <runs>/onnx; public/models to ship)")
    ap.add_argument("--check-shards", type=Path, default=REPO / "train/data/train", help="split with a clip for the parity check")
    ap.add_argument("--check-frames", type=int, default=300)
    ap.add_argument("--distance-filter", choices=("pairs", "body"),
                    help="the distance filter of the training data (default: from its shards' meta.json)")
    ap.add_argument("--allow-dirty", action="store_true",
                    help="export from a tree with uncommitted changes (experiments; the sidecar's git gets -dirty)")
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    git = provenance(REPO, a.allow_dirty)  # before anything is written: the first export would dirty public/models
    out = a.out or a.runs / "onnx"
    paths = []
    for kind in a.models.split(","):
        run = a.runs / kind
        ck = torch.load(run / "best.pt" if (run / "best.pt").is_file() else run / "ckpt.pt", map_location="cpu", weights_only=False)
        model = UIPModel(ModelConfig(**ck["model_args"]))
        model.load_state_dict(ck["model"])
        data_dir = Path(ck["config"]["data_dir"])
        extra = {"git": git, "train": {"git": ck.get("git"), "step": ck["step"], "best_val_loss": ck["best_val_loss"],
                                       "data_dir": ck["config"]["data_dir"]},
                 "training_data": training_data_note(data_dir),
                 "distance_filter": a.distance_filter or training_distance_filter(data_dir)}
        path = export_model(model, out, extra)
        paths.append(path)
        try:
            from train.shards import load_split
            x = load_split(a.check_shards, ("model_input",))[0].data["model_input"][:a.check_frames]
            print(f"{path}: onnxruntime vs PyTorch max |diff| {parity(model, path, x):.2e} over {len(x)} frames")
        except (OSError, ValueError) as e:
            print(f"{path}: parity check skipped ({e})")
    return paths


def training_distance_filter(data_dir: Path) -> str:
    """The pipeline's distance filter that made the training shards (`BuildConfig.distance_filter`;
    builds before it had only the pair filters). The app fuses the ranges the same way
    (the sidecar's `distance_filter`), so it must be known, not guessed."""
    meta = (data_dir if data_dir.is_absolute() else REPO / data_dir) / "meta.json"
    try:
        config = json.loads(meta.read_text())["builder"]["config"]
    except (OSError, KeyError, ValueError) as e:
        raise SystemExit(f"{meta}: cannot tell which distance filter made the training data ({e}); "
                         "pass --distance-filter") from e
    return config.get("distance_filter", "pairs")


def training_data_note(data_dir: Path) -> str:
    meta = (data_dir if data_dir.is_absolute() else REPO / data_dir) / "meta.json"
    try:
        m = json.loads(meta.read_text())
        archives = sorted({c["name"].split("/")[0] for c in m["clips"]})
        return f"train split of {data_dir} ({len(m['clips'])} clips from {', '.join(archives)}; builder {m['builder'].get('git')})"
    except (OSError, KeyError, ValueError):
        return f"train split of {data_dir}"


if __name__ == "__main__":
    main()
