"""Evaluates the pose models on the test split: accuracy, the Table-2 split and robustness.

    python -m train.evaluate [--runs train/runs/full | --model DIR] [--shards train/data/test]
                             [--models uip,imu_only,no_gcn] [--robustness] [--frontier 0,0.1,..] [--json OUT]

`--runs DIR` loads `DIR/<model>/best.pt` and runs each clip as one causal sequence
(identical to streaming, see test_pose_model.py); `--model DIR` runs the exported
`DIR/<model>.onnx` with onnxruntime one frame at a time, as the browser does.
Metrics (train/metrics.py): SIP error, global angle error, joint position error
(root-aligned, cm), jitter (km/s^3), translation error over 2 m and 5 m of travel,
overall and split by the clip's mean acceleration (<= / > 1 m/s^2, paper Table 2).
Each model runs with the output low-pass its checkpoint holds (`pose_smoothing`, chosen
by train/smoothing.py); `--frontier A,B,..` also runs it with each factor instead, which
shows what smoothing costs each model in accuracy and buys in jitter.

Robustness (`--robustness`), as perturbations of the shard's features that mimic what
the host pipeline would emit (or pass builder-made perturbed shards with `--shards DIR`,
and leave `--robustness` off):
- `noise_xK` (paper Fig. 9): the pipeline's distance error is scaled by K,
  d' = d_true + K (d - d_true), in head-pelvis units (d_true from `distance_true_m`);
  `noise_x0` gives the true distances (the paper's Table 1 tests with such), which shows
  how much a model reads them at all.
  The filtered error keeps its temporal correlation; a re-run of the EKF on K-times
  noisier ranges would filter it somewhat differently.
- `rounds_dropped_10pct`: 10 % of the 25 Hz UWB rounds are lost at random; frames of a
  lost round hold the last distances of a received one (sample and hold: the EKF would
  dead-reckon instead, which is no worse while it has not drifted).
- `node_distances_missing`: one limb node (lw, rw, lk, rk in turn, by clip) has no UWB
  at all: its five distances are NaN, which is what the pipeline emits when a pair's
  filter never got a range (its raw range is NaN too).
- `heading_drift_Kdps`: each node's orientation estimate drifts in heading at K deg/s
  (a 6-axis filter has no magnetometer to hold heading), each node its own direction,
  from zero at the clip's start; its world acceleration turns with it (gravity is
  about the vertical, so a heading error leaves it alone). The features are recomposed
  in the root frame from the drifted world quantities; distances are untouched, as UWB
  does not drift: what the paper's distances are for.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from train.body.skeleton import load_body
from train.layout import DIST, FPS, IGNORED_JOINTS, N_SENSORS
from train.metrics import per_frame_pose_errors, translation_errors
from train.rotations import quat_wxyz_to_rotmat
from train.shards import (EVAL_KEYS, LIMB_NODES, NLOS_THRESHOLD, Clip, drop_node_distances, heading_error, load_split,
                          source_content, source_group, split_train_val)

REPO = Path(__file__).resolve().parents[1]
KINDS = ("uip", "imu_only", "no_gcn")
SLOW_ACC = 1.0  # m/s^2, clip mean acceleration split (paper Table 2)
PAIRED = ("sip_err_deg", "pos_err_cm", "jitter_km_s3")  # per-frame figures the report compares clip-paired
TRANS = ("trans_err_2m_m", "trans_err_5m_m")  # per-window figures; a clip may have none
PER_CLIP = PAIRED + TRANS  # figures kept per clip (res["per_clip"]) and per source content (res["groups"])
NOISE_SCALES = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)  # x0: perfect distances (paper Table 1)
DRIFT_RATES_DEG_S = (1.0, 3.0)
UWB_ROUND_HZ = 25.0

# A predictor maps a clip's (T, 87) model input to local rotations (T, 24, 3, 3) and root positions (T, 3).
Predictor = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


# --- perturbations of the distance features --------------------------------------------------
def distance_noise(clip: Clip, scale: float) -> np.ndarray:
    x = clip.data["model_input"].copy()
    true = clip.data["distance_true_m"] / clip.data["distance_normaliser_m"][:, None]
    x[:, DIST] = true + scale * (x[:, DIST] - true)
    return x


def dropped_rounds(clip: Clip, fraction: float, rng: np.random.Generator) -> np.ndarray:
    x = clip.data["model_input"].copy()
    rounds = np.floor(np.arange(len(x)) * UWB_ROUND_HZ / FPS).astype(int)  # round of each frame
    lost = rng.random(rounds[-1] + 1) < fraction
    last = None
    for t in range(len(x)):
        if lost[rounds[t]] and last is not None:
            x[t, DIST] = x[last, DIST]
        elif not lost[rounds[t]]:
            last = t
    return x


def heading_drift(x: np.ndarray, rate_deg_s: np.ndarray) -> np.ndarray:
    """Model input (T, 87) with node k's heading drifting at rate_deg_s[k] (6,) from t = 0."""
    t = np.arange(len(x)) / FPS
    return heading_error(x, t[:, None] * np.asarray(rate_deg_s)[None])


def robustness_inputs(clips: list[Clip], seed: int = 0) -> dict[str, list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    sets = {f"noise_x{k:g}": [distance_noise(c, k) for c in clips] for k in NOISE_SCALES}
    sets["rounds_dropped_10pct"] = [dropped_rounds(c, 0.10, rng) for c in clips]
    sets["node_distances_missing"] = [drop_node_distances(c.data["model_input"], LIMB_NODES[i % len(LIMB_NODES)])
                                      for i, c in enumerate(clips)]
    for rate in DRIFT_RATES_DEG_S:  # each node drifts its own way: signs drawn per clip
        sets[f"heading_drift_{rate:g}dps"] = [heading_drift(c.data["model_input"], rate * rng.choice([-1.0, 1.0], N_SENSORS))
                                              for c in clips]
    return sets


def distance_error_cm(clips: list[Clip]) -> dict:
    """How far the distances the models read are from the truth, in cm: the normalised
    input scaled back by its normaliser, against the true sensor distances (missing
    distances left out), over all pairs and frames, and split by line of sight (the
    pair's occluded fraction below / at or above Eq. 11's threshold)."""
    errs, nlos = [], []
    for c in clips:
        true = c.data["distance_true_m"].astype(np.float64)
        read = c.data["model_input"][:, DIST].astype(np.float64) * c.data["distance_normaliser_m"][:, None]
        e = 100.0 * (read - true)
        ok = np.isfinite(e)
        errs.append(e[ok])
        nlos.append(c.data["occluded_fraction"][ok] >= NLOS_THRESHOLD)
    e, occluded = np.concatenate(errs), np.concatenate(nlos)

    def stats(v):
        return {"mean_abs": float(np.abs(v).mean()), "rmse": float(np.sqrt((v ** 2).mean())), "mean": float(v.mean()),
                "n": int(len(v))} if len(v) else None
    return {**stats(e), "los": stats(e[~occluded]), "nlos": stats(e[occluded])}


# --- predictors --------------------------------------------------------------------------------
def load_checkpoint(run_dir: Path) -> dict:
    """best.pt of a run dir (ckpt.pt while it has none)."""
    import torch
    path = run_dir / "best.pt" if (run_dir / "best.pt").is_file() else run_dir / "ckpt.pt"
    return torch.load(path, map_location="cpu", weights_only=False)


def checkpoint_predictor(ck: dict, pose_smoothing: float | None = None, leaf_smoothing: float | None = None) -> Predictor:
    """A loaded checkpoint's model; pose_smoothing and leaf_smoothing override the low-passes
    it was given (train/smoothing.py)."""
    import torch

    from train.model import ModelConfig, UIPModel
    args = {**ck["model_args"], **{k: v for k, v in (("pose_smoothing", pose_smoothing), ("leaf_smoothing", leaf_smoothing))
                                   if v is not None}}
    model = UIPModel(ModelConfig(**args)).eval()
    model.load_state_dict(ck["model"])

    @torch.no_grad()
    def predict(x: np.ndarray):
        out, _ = model(torch.as_tensor(x, dtype=torch.float32)[None])
        return out["rot_local"][0].double().numpy(), out["root_pos"][0].double().numpy()
    predict.pose_smoothing, predict.leaf_smoothing = model.cfg.pose_smoothing, model.cfg.leaf_smoothing
    return predict


def true_positions_row(ck: dict, clips: list[Clip], body) -> dict:
    """The model with its decoder reading the true leaf positions instead of its branches'
    estimate (PyTorch only): how much better positions could make the pose, at most, for
    this decoder. A decoder that ignores its position input gains nothing here."""
    import torch

    from train.model import ModelConfig, UIPModel
    model = UIPModel(ModelConfig(**ck["model_args"])).eval()
    model.load_state_dict(ck["model"])
    per = []
    for c in clips:
        target = torch.as_tensor(c.data["leaf_pos_root"] / c.data["distance_normaliser_m"][:, None, None],
                                 dtype=torch.float32)[None]

        @torch.no_grad()
        def predict(x, target=target):
            out, _ = model(torch.as_tensor(x, dtype=torch.float32)[None], decoder_input=lambda est: target)
            return out["rot_local"][0].double().numpy(), out["root_pos"][0].double().numpy()
        per.append(evaluate(predict, [c], body=body))
    frames = sum(r["frames"] for r in per)
    return {k: sum(r[k] * r["frames"] for r in per) / frames for k in PAIRED} | {"frames": frames, "clips": len(per)}


def translation_sources_row(ck: dict, clips: list[Clip]) -> dict:
    """The model's translation with one of its inputs replaced by the truth (PyTorch only),
    which shows what limits it: `true_contacts`, the stance foot and its weight from the
    shard's contact labels; `true_root_velocity`, the true root velocity (root frame, turned
    into the world by the pelvis node's orientation as the model turns its own) and no stance
    foot; `true_height`, the predicted path with the true height. All through the model's own
    `TranslationIntegrator`; a near-zero `true_root_velocity` shows the frame and the
    integration are right, so what is left is the estimate's."""
    import torch

    from train.model import ModelConfig, UIPModel
    model = UIPModel(ModelConfig(**ck["model_args"])).eval()
    model.load_state_dict(ck["model"])
    errs: dict[str, dict[str, list]] = {}
    for c in clips:
        gt = c.data["root_trans"].astype(np.float64)
        with torch.no_grad():
            out, _ = model(torch.as_tensor(c.data["model_input"], dtype=torch.float32)[None])
            s = model.initial_state(1)

            def path(contact_prob, vel_root, out=out, s=s):
                root = model.translation(out["rot_local"], contact_prob, vel_root, s["trans"], s["prev_feet"], s["has_prev"])[1]
                return root[0].double().numpy()
            paths = {"predicted": out["root_pos"][0].double().numpy(),
                     "true_contacts": path(torch.as_tensor(c.data["contact"], dtype=torch.float32)[None], out["vel_root"]),
                     "true_root_velocity": path(torch.zeros_like(out["contact_prob"]),
                                                torch.as_tensor(c.data["root_vel_root"] * FPS, dtype=torch.float32)[None])}
        paths["true_height"] = paths["predicted"].copy()
        paths["true_height"][:, 1] = gt[:, 1]
        for name, p in paths.items():
            e = errs.setdefault(name, {k: [] for k in TRANS})
            e["trans_err_2m_m"].append(translation_errors(p, gt, 2.0))
            e["trans_err_5m_m"].append(translation_errors(p, gt, 5.0))
    mean = lambda v: float(np.concatenate(v).mean()) if sum(map(len, v)) else None  # noqa: E731 (no window that long)
    return {name: {k: mean(v) for k, v in e.items()} for name, e in errs.items()}


def onnx_predictor(onnx_path: Path, chunk: int = 8) -> Predictor:
    """Streams a clip through an exported step model (export.py layout), `chunk` frames per
    call with the state fed back, as the browser worker runs it (a step's frames at once)."""
    import onnxruntime as ort
    sidecar = json.loads(onnx_path.with_suffix(".json").read_text())
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])
    states = sidecar["state"]  # [{"name", "shape", "output"}], in input order
    names = [o.name for o in sess.get_outputs()]

    def predict(x: np.ndarray):
        s = {st["name"]: np.zeros(st["shape"], np.float32) for st in states}
        quats, roots = [], []
        for t in range(0, len(x), chunk):
            named = dict(zip(names, sess.run(None, {"model_input": x[None, t:t + chunk].astype(np.float32), **s})))
            quats.append(named["pose_local_wxyz"][0])
            roots.append(named["root_pos_m"][0])
            s = {st["name"]: named[st["output"]] for st in states}
        return quat_wxyz_to_rotmat(np.concatenate(quats).astype(np.float64)), np.concatenate(roots).astype(np.float64)
    predict.pose_smoothing = sidecar["model_args"].get("pose_smoothing", 0.0)
    predict.leaf_smoothing = sidecar["model_args"].get("leaf_smoothing", 0.0)
    return predict


def dumps(results: dict) -> str:
    """JSON with one line per [sum, count] pair of `per_clip` (indent 1 elsewhere): the
    frontier's per-clip figures would otherwise take four lines each."""
    import re
    return re.sub(r"\[\n\s*(-?[0-9.eE+-]+),\n\s*([0-9]+)\n\s*\]", r"[\1, \2]", json.dumps(results, indent=1))


# --- evaluation --------------------------------------------------------------------------------
def evaluate(predict: Predictor, clips: list[Clip], inputs: list[np.ndarray] | None = None, body=None) -> dict:
    """Metrics over clips (frame-weighted means), overall and by the clip's mean |a|."""
    body = body or load_body()
    per_clip = []
    for i, clip in enumerate(clips):
        rot, root = predict(clip.data["model_input"] if inputs is None else inputs[i])
        gt = quat_wxyz_to_rotmat(clip.data["pose_local_wxyz"].astype(np.float64))
        err = per_frame_pose_errors(rot, gt, body)
        gt_root = clip.data["root_trans"].astype(np.float64)
        err["trans_err_2m_m"] = translation_errors(root, gt_root, 2.0)
        err["trans_err_5m_m"] = translation_errors(root, gt_root, 5.0)
        per_clip.append((float(clip.data["acc_mag"].mean()), err))

    def summary(group):
        out = {}
        for k in group[0][1] if group else []:
            vals = np.concatenate([e[k] for _, e in group])
            out[k] = float(vals.mean()) if len(vals) else None
        out["frames"] = int(sum(len(e["pos_err_cm"]) for _, e in group))
        out["clips"] = len(group)
        return out

    res = summary(per_clip)
    # Per clip: each figure's sum and count, so that paired comparisons can resample clips
    # (train.report's intervals) and reproduce the frame-weighted means exactly.
    res["per_clip"] = [{"name": clip.name, **{k: [float(e[k].sum()), int(len(e[k]))] for k in PER_CLIP}}
                       for clip, (_, e) in zip(clips, per_clip)]
    res["groups"] = group_figures(res["per_clip"])
    for name, group in (("acc_le_1", [p for p in per_clip if p[0] <= SLOW_ACC]), ("acc_gt_1", [p for p in per_clip if p[0] > SLOW_ACC])):
        s = summary(group)
        res[name] = {k: v for k, v in s.items() if not k.startswith("trans_err")}
    return res


def group_figures(per_clip: list[dict]) -> dict:
    """Frame-weighted SIP and position error, and window-weighted translation error, per
    source content (`shards.source_content`: a Bandai content type over its styles, a CMU
    subject), so a reader sees where a model is good and where not."""
    acc: dict[str, dict] = {}
    for pc in per_clip:
        g = acc.setdefault(source_content(source_group(pc["name"])), {"clips": 0, **{k: [0.0, 0] for k in PER_CLIP}})
        g["clips"] += 1
        for k in PER_CLIP:
            g[k][0] += pc[k][0]
            g[k][1] += pc[k][1]
    return {name: {"clips": g["clips"], "frames": g["pos_err_cm"][1],
                   **{k: g[k][0] / g[k][1] if g[k][1] else None for k in PER_CLIP}} for name, g in sorted(acc.items())}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description="Evaluate pose models on the test split.")
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--runs", type=Path, default=REPO / "train/runs/full", help="training run dir with <model>/best.pt")
    src.add_argument("--model", type=Path, help="dir with exported <model>.onnx + .json (streamed with onnxruntime)")
    ap.add_argument("--shards", type=Path, help="test split shards (default train/data/test; or builder-perturbed ones); "
                    "with --validation, train shards whose validation clips to take (default: the training's own)")
    ap.add_argument("--models", help="comma-separated model kinds (default: all three; with --model, those whose .onnx the dir holds)")
    ap.add_argument("--robustness", action="store_true", help="also the perturbations (distance noise, dropped rounds, missing node, heading drift)")
    ap.add_argument("--frontier", help="comma-separated output low-pass factors: each model's SIP error, position "
                    "error and jitter with each instead of its own (train/smoothing.py), under res['frontier']")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=DIR",
                    help="also a robustness row from builder-perturbed shards (e.g. nlos_bias=train/data/test-nlos_bias-0.1)")
    ap.add_argument("--validation", action="store_true", help="the validation clips of the first model's training "
                    "(its val_fraction and seed, of its data_dir or of --shards) instead of the test split")
    ap.add_argument("--max-clips", type=int, default=0, help="first N clips only (quick looks; 0: all)")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--threads", type=int, default=1, help="torch CPU threads (1: see TrainConfig.threads)")
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if not a.model:  # the ONNX runner needs no torch
        import torch
        torch.set_num_threads(a.threads)

    if a.models is None:
        a.models = ",".join(k for k in KINDS if not a.model or (a.model / f"{k}.onnx").is_file())
        if not a.models:
            raise SystemExit(f"{a.model}: no exported model ({', '.join(k + '.onnx' for k in KINDS)})")
    if a.validation:
        if a.model:
            raise SystemExit("--validation reads the training config of a checkpoint: use --runs")
        cfg = load_checkpoint(a.runs / a.models.split(",")[0])["config"]
        a.shards = a.shards or REPO / cfg["data_dir"]
        clips = split_train_val(load_split(a.shards, EVAL_KEYS), cfg["val_fraction"], cfg["seed"])[1]
    else:
        a.shards = a.shards or REPO / "train/data/test"
        clips = load_split(a.shards, EVAL_KEYS)
    clips = clips[:a.max_clips] if a.max_clips else clips
    robust = robustness_inputs(clips) if a.robustness else {}
    variants = {}
    for spec in a.variant:
        name, _, path = spec.partition("=")
        if not path:
            raise SystemExit(f"--variant {spec!r}: expected NAME=SHARD_DIR")
        variants[name] = load_split(Path(path), EVAL_KEYS)
    body = load_body()
    results = {"models": {}, "shards": str(a.shards), "clips": len(clips),
               "source": str(a.model or a.runs), "runner": "onnxruntime, streaming" if a.model else "pytorch, sequence",
               "convention": f"root and joints {list(IGNORED_JOINTS)} identity in prediction and ground truth; canonical body FK",
               "distance_error_cm": distance_error_cm(clips)}
    for kind in a.models.split(","):
        ck = None if a.model else load_checkpoint(a.runs / kind)
        predict = onnx_predictor(a.model / f"{kind}.onnx") if a.model else checkpoint_predictor(ck)
        res = evaluate(predict, clips, body=body)
        res["pose_smoothing"] = predict.pose_smoothing  # the output low-pass these figures are with
        res["leaf_smoothing"] = predict.leaf_smoothing  # ... and the leaf correction's
        if robust or variants:
            # Per-clip figures are kept for the distance-noise rows: the targets compare those pairwise.
            keep = lambda name, k: not (k.startswith("acc_") or k == "groups" or  # noqa: E731
                                        (k == "per_clip" and name not in ("noise_x0", "noise_x1")))
            res["robustness"] = {name: {k: v for k, v in evaluate(predict, clips, inp, body).items() if keep(name, k)}
                                 for name, inp in robust.items()}
            for name, vclips in variants.items():  # builder-perturbed shards: their own inputs and truth
                res["robustness"][name] = {k: v for k, v in evaluate(predict, vclips, body=body).items() if keep(name, k)}
            if robust and ck is not None:
                res["robustness"]["true_leaf_positions"] = true_positions_row(ck, clips, body)
                res["translation_sources"] = translation_sources_row(ck, clips)
        if a.frontier and not a.model:
            res["frontier"] = {}
            for alpha in (float(v) for v in a.frontier.split(",")):
                f = evaluate(checkpoint_predictor(ck, alpha), clips, body=body)
                res["frontier"][str(alpha)] = {k: f[k] for k in PAIRED} | {"per_clip": f["per_clip"]}
        if a.model:  # what the sidecar says about the exported checkpoint, for the report
            side = json.loads((a.model / f"{kind}.json").read_text())
            res["train"] = {**side.get("train", {}), "export_git": side.get("git"), "params": side.get("params")}
        results["models"][kind] = res
        print(f"{kind:9s} SIP {res['sip_err_deg']:6.2f} deg  angle {res['angle_err_deg']:6.2f} deg  pos {res['pos_err_cm']:6.2f} cm  "
              f"jitter {res['jitter_km_s3']:6.3f} km/s3  trans 2 m {res['trans_err_2m_m']} m  5 m {res['trans_err_5m_m']} m", flush=True)
        for alpha, f in res.get("frontier", {}).items():
            print(f"  output low-pass {alpha:5s}     SIP {f['sip_err_deg']:6.2f}  pos {f['pos_err_cm']:6.2f}  jitter {f['jitter_km_s3']:6.3f}")
        for name, r in res.get("robustness", {}).items():
            print(f"  {name:24s} SIP {r['sip_err_deg']:6.2f}  pos {r['pos_err_cm']:6.2f}  jitter {r['jitter_km_s3']:6.3f}")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(dumps(results))
    return results


if __name__ == "__main__":
    main()
