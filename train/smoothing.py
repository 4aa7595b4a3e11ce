"""Chooses each model's low-passes on validation clips: UIP's on the distances' correction of
its leaf positions (`ModelConfig.leaf_smoothing`), then every model's on its output
(`ModelConfig.pose_smoothing`).

    python -m train.smoothing --runs train/runs/refine [--reference imu_only]

Why: a causal low-pass on the output joint rotations (`model.CausalSmoother`, factor
alpha per frame) cuts jitter far faster than it costs accuracy (pose.md: alpha 0.2 takes
11.5 % off IMU only's jitter for 0.12 % of its SIP error), so how far to smooth is a choice
between accuracy and jitter, made once, here, by one rule for every kind:

    a model may spend at most half of its validation accuracy gain over the reference
    (IMU only, unsmoothed) on smoothness: the strongest alpha of GRID at which its SIP and
    its position error both stay at or below own + max(0, reference - own) / 2, `own`
    being its unsmoothed error.

The reference itself has no gain to spend and gets the strongest alpha that costs it
nothing (usually none). The errors grow with alpha, so the grid is walked upwards and
stops at the first alpha over the limit. The validation clips are the training run's
(`shards.split_train_val`, same seed), run as whole sequences.

Before that, for a model with a distance correction (UIP): the low-pass on the correction
the distances make to the LSTM's leaf positions, by a stricter rule, since it is meant to
cost nothing: the strongest factor of LEAF_GRID at which its validation SIP and position
errors both stay at or below those without it. The distance noise in that correction
changes from frame to frame and the LSTM error it corrects slowly, so up to a point this
makes the model both smoother and more accurate; `own` above is then the model with it.

Writes both into each model's best.pt `model_args` (evaluate and export read them there)
and every factor tried, with its validation figures, into best.pt's `pose_smoothing_rule`
and `<run>/smoothing.json` (the leaf choice under "leaf"). Running it again recomputes
the same choice.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from train.body.skeleton import load_body
from train.evaluate import PAIRED as FIGURES
from train.evaluate import checkpoint_predictor, evaluate
from train.shards import EVAL_KEYS, Clip, load_split, split_train_val

REPO = Path(__file__).resolve().parents[1]
GRID = tuple(round(0.01 * i, 2) for i in range(91))  # 0 .. 0.9
LEAF_GRID = tuple(round(0.05 * i, 2) for i in range(20))  # 0 .. 0.95
SHARE = 0.5  # of the accuracy gain over the reference that smoothing may spend
LIMITED = ("sip_err_deg", "pos_err_cm")


def figures(ck: dict, alpha: float, clips: list[Clip], body, leaf: float | None = None) -> dict[str, float]:
    """SIP error, position error and jitter of a checkpoint with the output low-pass set to
    alpha and the leaf correction's to `leaf` (None: as it is; train.evaluate, each clip one
    causal sequence)."""
    res = evaluate(checkpoint_predictor(ck, alpha, leaf), clips, body=body)
    return {k: res[k] for k in FIGURES}


def choose_leaf(tried: dict[float, dict]) -> float:
    """The strongest factor of `tried` (ascending, from 0) at which no LIMITED figure exceeds
    its value without the low-pass."""
    best = 0.0
    for factor, f in sorted(tried.items()):
        if any(f[k] > tried[0.0][k] for k in LIMITED):
            break
        best = factor
    return best


def select_leaf(ck: dict, clips: list[Clip], body) -> dict:
    """Runs the leaf rule on a UIP checkpoint, sets its `leaf_smoothing`; returns the record."""
    tried = {0.0: figures(ck, 0.0, clips, body, 0.0)}
    for factor in LEAF_GRID[1:]:
        tried[factor] = figures(ck, 0.0, clips, body, factor)
        if choose_leaf(tried) != factor:
            break
    factor = choose_leaf(tried)
    ck["model_args"]["leaf_smoothing"] = factor
    f0, f = tried[0.0], tried[factor]
    print(f"[{ck['model_args']['kind']}] leaf correction low-pass {factor}: validation SIP {f0['sip_err_deg']:.3f} -> "
          f"{f['sip_err_deg']:.3f} deg, pos {f0['pos_err_cm']:.3f} -> {f['pos_err_cm']:.3f} cm, jitter "
          f"{f0['jitter_km_s3']:.4f} -> {f['jitter_km_s3']:.4f} km/s3 (no output low-pass)", flush=True)
    return {"rule": f"strongest factor in {LEAF_GRID[0]}..{LEAF_GRID[-1]} (step 0.05) whose validation SIP and "
                    "position errors stay at or below those without it (no output low-pass)",
            "chosen": factor, "tried": {str(a): v for a, v in tried.items()}}


def choose(tried: dict[float, dict], reference: dict[str, float]) -> float:
    """The strongest alpha of `tried` (ascending, from 0) within the rule's limits."""
    own = tried[0.0]
    limit = {k: own[k] + SHARE * max(0.0, reference[k] - own[k]) for k in LIMITED}
    best = 0.0
    for alpha, f in sorted(tried.items()):
        if any(f[k] > limit[k] for k in LIMITED):
            break
        best = alpha
    return best


def select(run_root: Path, kinds: list[str], reference: str, clips: list[Clip]) -> dict[str, float]:
    """Runs the rule for each kind's best.pt under run_root; returns kind -> alpha."""
    body = load_body()
    cks = {k: torch.load(run_root / k / "best.pt", map_location="cpu", weights_only=False) for k in {*kinds, reference}}
    ref = figures(cks[reference], 0.0, clips, body)
    chosen = {}
    for kind in kinds:
        ck = cks[kind]
        leaf = select_leaf(ck, clips, body) if ck["model_args"]["kind"] == "uip" else None
        tried = {0.0: ref if kind == reference else figures(ck, 0.0, clips, body)}
        for alpha in GRID[1:]:
            tried[alpha] = figures(ck, alpha, clips, body)
            if choose(tried, ref) != alpha:
                break
        alpha = choose(tried, ref)
        chosen[kind] = alpha
        rule = {"rule": f"strongest alpha in {GRID[0]}..{GRID[-1]} (step 0.01) whose validation SIP and position "
                        f"errors stay within own + {SHARE} x max(0, {reference} - own)",
                "reference": reference, "reference_unsmoothed": ref, "validation_clips": len(clips),
                "validation_frames": int(sum(c.frames for c in clips)), "chosen": alpha,
                "grid_end_reached": alpha == GRID[-1], "tried": {str(a): f for a, f in tried.items()},
                **({"leaf": leaf} if leaf else {})}
        ck["model_args"]["pose_smoothing"] = alpha
        ck["pose_smoothing_rule"] = rule
        torch.save(ck, run_root / kind / "best.pt")
        (run_root / kind / "smoothing.json").write_text(json.dumps(rule, indent=1))
        f0, f = tried[0.0], tried[alpha]
        print(f"[{kind}] output low-pass alpha {alpha}: validation SIP {f0['sip_err_deg']:.3f} -> {f['sip_err_deg']:.3f} deg, "
              f"pos {f0['pos_err_cm']:.3f} -> {f['pos_err_cm']:.3f} cm, jitter {f0['jitter_km_s3']:.4f} -> "
              f"{f['jitter_km_s3']:.4f} km/s3 ({reference}: {ref['sip_err_deg']:.3f}, {ref['pos_err_cm']:.3f}, "
              f"{ref['jitter_km_s3']:.4f})", flush=True)
    return chosen


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description="Choose each model's output low-pass on validation clips.")
    ap.add_argument("--runs", type=Path, default=REPO / "train/runs/refine", help="run dir with <model>/best.pt")
    ap.add_argument("--models", default="uip,no_gcn,imu_only")
    ap.add_argument("--reference", default="imu_only")
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    cfg = torch.load(a.runs / a.reference / "best.pt", map_location="cpu", weights_only=False)["config"]
    torch.set_num_threads(cfg["threads"])
    clips = split_train_val(load_split(REPO / cfg["data_dir"], EVAL_KEYS), cfg["val_fraction"], cfg["seed"])[1]
    return select(a.runs, a.models.split(","), a.reference, clips)


if __name__ == "__main__":
    main()
