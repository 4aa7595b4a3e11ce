"""Leaf-sensor position error of each branch of a trained model on the validation windows.

    python -m train.branches train/runs/full/uip/best.pt [--data train/data/train] [--true-distances]

Prints the mean error (head-pelvis units, as the model works) of the LSTM branch's P_t,
the DA-GCN's P_s and the fused positions the decoder reads, per leaf, and how the fusion
gate (Eq. 8) weighs them: the evidence behind pose.md's analysis of the GCN branch.
`--true-distances` feeds the distances of the true sensor positions instead of the
measured ones: how much more the branches would get out of perfect ranging.
Validation windows are carved from the train split exactly as `train.train` does.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from train.layout import DIST, SENSORS
from train.model import ModelConfig, UIPModel, pairwise_distances
from train.shards import TRAIN_KEYS, fixed_windows, load_split, split_train_val, to_batch


def branch_errors(ckpt_path: str, data_dir: str, true_distances: bool = False) -> dict:
    ck = torch.load(ckpt_path, map_location="cpu", weights_only=False)
    cfg = ck["config"]
    model = UIPModel(ModelConfig(**ck["model_args"])).eval()
    model.load_state_dict(ck["model"])
    _, val = split_train_val(load_split(data_dir, TRAIN_KEYS), cfg["val_fraction"], cfg["seed"])
    windows = fixed_windows(val, cfg["seq_len"], cfg["eval_windows"])
    errs: dict[str, list[np.ndarray]] = {"p_lstm": [], "p_gcn": [], "p_fused": []}
    cm: dict[str, list[np.ndarray]] = {k: [] for k in errs}  # the same errors in cm (the wearer's head-pelvis)
    gates = []
    with torch.no_grad():
        for i in range(0, len(windows), cfg["batch_size"]):
            b = to_batch(windows[i:i + cfg["batch_size"]])
            target = b["leaf_pos_root"] / b["normaliser_m"][..., None, None]
            x = b["model_input"].clone()
            if true_distances:  # in the input's unit
                x[..., DIST] = b["dist_true"]
            out, _ = model(x)
            for k in errs:
                if out[k] is not None:
                    errs[k].append((out[k] - target).norm(dim=-1).numpy())
                    cm[k].append(100.0 * ((out[k] - target).norm(dim=-1) * b["normaliser_m"][..., None]).numpy())
            if out["gate"] is not None:
                gates.append(out["gate"].numpy())
    res = {"step": ck["step"], "windows": len(windows)}
    for k, v in errs.items():
        if v:
            e = np.concatenate(v)
            res[k] = {"mean": float(e.mean()), "mean_cm": float(np.concatenate(cm[k]).mean()),
                      "per_leaf": dict(zip(SENSORS[:5], e.mean((0, 1)).round(4).tolist()))}
    if gates:
        g = np.concatenate(gates)
        res["gate"] = {"lstm_weight_mean": float(g.mean()), "gcn_only": float((g == 0).mean()), "lstm_only": float((g == 1).mean())}
    return res


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--data", default="train/data/train")
    ap.add_argument("--true-distances", action="store_true", help="the true sensors' distances instead of the measured")
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    torch.set_num_threads(1)
    res = branch_errors(a.checkpoint, a.data, a.true_distances)
    print(f"step {res['step']}, {res['windows']} validation windows, {'true' if a.true_distances else 'measured'} "
          "distances; leaf error, head-pelvis units")
    for k in ("p_lstm", "p_gcn", "p_fused"):
        if k in res:
            print(f"  {k:8s} {res[k]['mean']:.4f} ({res[k]['mean_cm']:.1f} cm)  " + "  ".join(f"{s} {v:.3f}" for s, v in res[k]["per_leaf"].items()))
    if "gate" in res:
        g = res["gate"]
        print(f"  gate: LSTM weight {g['lstm_weight_mean']:.3f} on average; GCN alone in {100 * g['gcn_only']:.0f} % of "
              f"the leaf-frames, LSTM alone in {100 * g['lstm_only']:.0f} %")
    return res


if __name__ == "__main__":
    main()
