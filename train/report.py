"""Writes docs/results/pose.md from the evaluation JSON (`python -m train.evaluate --json`).

    python -m train.report docs/results/pose.json [--merge A.json B.json ...] [--onnx ONNX.json]
                           [--runs train/runs/refine] [--stage1 train/runs/full/imu_only]
                           [--scratch docs/results/pose-scratch.json] [--out docs/results/pose.md]

`--merge` first combines the per-model JSON files of separate evaluate runs (same shards,
same code) into the first argument. `--onnx` adds the check of the shipped ONNX files
(`python -m train.evaluate --model public/models --models uip --json ONNX.json`).
`--scratch` adds the table of the three models trained from scratch (an earlier evaluate
JSON). Also writes the shipped model's card, public/models/model-card.md.
Every figure in the page comes from these files; nothing is typed in by hand.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from train.evaluate import dumps

REPO = Path(__file__).resolve().parents[1]
NAMES = {"uip": "UIP (ours)", "imu_only": "IMU only (w/o inter-sensor distances)", "no_gcn": "w/o DA-GCN (distances into the LSTM)"}
METRICS = [("sip_err_deg", "SIP err (°)", 2), ("angle_err_deg", "angle err (°)", 2), ("pos_err_cm", "pos err (cm)", 2),
           ("jitter_km_s3", "jitter (km/s³)", 3)]
TRANS = [("trans_err_2m_m", "trans err 2 m (m)", 3), ("trans_err_5m_m", "trans err 5 m (m)", 3)]


def fmt(v, digits):
    return "—" if v is None else f"{v:.{digits}f}"


def rel(a, b):
    """Change of a against b, percent."""
    return 100.0 * (a - b) / b


def paired_interval(a: dict, b: dict, key: str, n: int = 2000, seed: int = 0) -> tuple[float, float] | None:
    """95 % interval of the change of model a against b (percent) in `key`'s frame-weighted
    mean, from resampling the test clips with replacement, the same clips for both (paired):
    how much of the change the choice of clips could make. None without per-clip figures."""
    import numpy as np
    if "per_clip" not in a or "per_clip" not in b or len(a["per_clip"]) != len(b["per_clip"]):
        return None
    sa, ca = np.array([c[key] for c in a["per_clip"]]).T
    sb, cb = np.array([c[key] for c in b["per_clip"]]).T
    idx = np.random.default_rng(seed).integers(0, len(sa), size=(n, len(sa)))
    change = 100.0 * ((sa[idx].sum(1) / ca[idx].sum(1)) / (sb[idx].sum(1) / cb[idx].sum(1)) - 1.0)
    lo, hi = np.percentile(change, [2.5, 97.5])
    return float(lo), float(hi)


def table(models: dict, key: str | None, with_trans: bool) -> list[str]:
    cols = METRICS + (TRANS if with_trans else [])
    lines = ["| model | " + " | ".join(c[1] for c in cols) + " | frames |", "|---" * (len(cols) + 2) + "|"]
    for kind in ("uip", "no_gcn", "imu_only"):
        if kind not in models:
            continue
        m = models[kind] if key is None else models[kind][key]
        lines.append(f"| {NAMES[kind]} | " + " | ".join(fmt(m.get(c[0]), c[2]) for c in cols) + f" | {m['frames']:,} |")
    return lines


def smoothing_section(models: dict, runs: Path) -> list[str]:
    """The output low-pass: each model's factor and the rule's validation figures
    (<run>/smoothing.json), and the test figures of every model at every factor (evaluate
    --frontier), with UIP against IMU only at equal factors."""
    rules = {k: json.loads((runs / k / "smoothing.json").read_text()) for k in ("uip", "no_gcn", "imu_only")
             if (runs / k / "smoothing.json").is_file()}
    fronts = {k: m["frontier"] for k, m in models.items() if "frontier" in m}
    if not rules and not fronts:
        return []
    out = ["## Output low-pass (`train/smoothing.py`)", "",
           "Each model's output joint rotations pass a causal low-pass, `pose_smoothing` = α: the α^age-weighted mean "
           "of the last 30 frames' rotations (their first two columns, re-orthonormalised; `model.CausalSmoother`), a "
           "mean delay of α/(1−α) frames. It has no weights and is not trained with; α is chosen after training, on "
           "the validation clips, by one rule for every kind (`python -m train.smoothing`, run by stage 2 itself): a model "
           "may spend at most half of its validation accuracy gain over IMU only (unsmoothed) on smoothness, i.e. "
           "the strongest α (steps of 0.01) at which its SIP and position errors stay within its own unsmoothed "
           "error plus half the gap to IMU only's. IMU only has no gain to spend.", ""]
    if rules:
        r0 = next(iter(rules.values()))
        out += [f"Validation ({r0['validation_clips']} clips, {r0['validation_frames']:,} frames, held out of training):", "",
                "| model | α | SIP err (°) | pos err (cm) | jitter (km/s³) | delay |", "|---|---|---|---|---|---|"]
        for kind, r in rules.items():
            f0, f = r["tried"]["0.0"], r["tried"][str(r["chosen"])]
            out.append(f"| {NAMES[kind]} | {r['chosen']:.2f} | {f0['sip_err_deg']:.3f} → {f['sip_err_deg']:.3f} | "
                       f"{f0['pos_err_cm']:.3f} → {f['pos_err_cm']:.3f} | {f0['jitter_km_s3']:.4f} → {f['jitter_km_s3']:.4f} | "
                       f"{1000 * r['chosen'] / (1 - r['chosen']) / 60:.1f} ms |")
        out.append("")
        for kind, r in rules.items():
            if "leaf" not in r:
                continue
            lf = r["leaf"]
            f0, f = lf["tried"]["0.0"], lf["tried"][str(lf["chosen"])]
            out += [f"Before it, {NAMES[kind].split(' (')[0]}'s leaf positions: the correction the distances make to its "
                    "LSTM's estimate (multilateration and DA-GCN) passes the same kind of low-pass before the decoder and "
                    "the closed-form limbs read it (`leaf_smoothing`, 60 frames kept), chosen first by a stricter rule: the "
                    "strongest factor (steps of 0.05) at which the validation SIP and position errors stay at or below "
                    f"those without it. Factor {lf['chosen']:.2f}, no output low-pass: SIP {f0['sip_err_deg']:.3f} → "
                    f"{f['sip_err_deg']:.3f}°, position {f0['pos_err_cm']:.3f} → {f['pos_err_cm']:.3f} cm, jitter "
                    f"{f0['jitter_km_s3']:.4f} → {f['jitter_km_s3']:.4f} km/s³ (the rows above start from it). The "
                    "distance noise in that correction changes from frame to frame, the LSTM error it corrects slowly.", ""]
    if fronts:
        alphas = list(next(iter(fronts.values())))
        kinds = [k for k in ("uip", "no_gcn", "imu_only") if k in fronts]
        out += ["Test split, every model at each α (`--frontier`): SIP error (°) / position error (cm) / jitter (km/s³):", "",
                "| α | " + " | ".join(NAMES[k] for k in kinds) + " |", "|---" * (len(kinds) + 1) + "|"]
        for a in alphas:
            out.append(f"| {float(a):.2f} | " + " | ".join(
                f"{fronts[k][a]['sip_err_deg']:.2f} / {fronts[k][a]['pos_err_cm']:.2f} / {fronts[k][a]['jitter_km_s3']:.3f}"
                for k in kinds) + " |")
        out.append("")
        if "uip" in fronts and "imu_only" in fronts:
            out += ["UIP against IMU only at the same α (paired 95 % intervals as above):", "",
                    "| α | SIP error | position error | jitter |", "|---|---|---|---|"]
            for a in alphas:
                u, i = fronts["uip"][a], fronts["imu_only"][a]
                cells = []
                for key in ("sip_err_deg", "pos_err_cm", "jitter_km_s3"):
                    ci = paired_interval(u, i, key)
                    cells.append(f"{rel(u[key], i[key]):+.2f} %" + ("" if ci is None else f" ({ci[0]:+.2f} … {ci[1]:+.2f})"))
                out.append(f"| {float(a):.2f} | " + " | ".join(cells) + " |")
            out.append("")
    return out


def targets_section(res: dict, u: dict, i: dict) -> list[str]:
    """The issue's targets, each measured: UIP against IMU only with the true distances
    (noise x0) and the simulated measured ones (x1, the shards' own), jitter without any
    output low-pass, translation, and the filtered distances' error."""
    def change(a, b, key, need):
        if a is None or b is None or a.get(key) is None or b.get(key) is None:
            return None
        c = rel(a[key], b[key])
        ci = paired_interval(a, b, key)
        return [f"{c:+.2f} %", "—" if ci is None else f"{ci[0]:+.2f} … {ci[1]:+.2f} %", f"≤ {need:+.0f} %",
                "yes" if c <= need else "no"]
    rob_u, rob_i = u.get("robustness", {}), i.get("robustness", {})
    rows = []
    for label, a, b, key, need in (
            ("SIP error, true distances (noise ×0)", rob_u.get("noise_x0"), rob_i.get("noise_x0"), "sip_err_deg", -12),
            ("position error, true distances (noise ×0)", rob_u.get("noise_x0"), rob_i.get("noise_x0"), "pos_err_cm", -12),
            ("SIP error, measured distances (noise ×1)", u, i, "sip_err_deg", -8),
            ("position error, measured distances (noise ×1)", u, i, "pos_err_cm", -8)):
        cells = change(a, b, key, need)
        if cells:
            rows.append(f"| {label} | " + " | ".join(cells) + " |")
    f_u, f_i = u.get("frontier", {}).get("0.0"), i.get("frontier", {}).get("0.0")
    if f_u and f_i:
        cells = change(f_u, f_i, "jitter_km_s3", 0)
        rows.append(f"| jitter without output low-pass, noise ×1 | {cells[0]} | {cells[1]} | ≤ IMU only's | {cells[3]} |")
    for key, label, need in (("trans_err_2m_m", "UIP translation error, 2 m windows", 0.30),
                             ("trans_err_5m_m", "UIP translation error, 5 m windows", 0.40)):
        if u.get(key) is not None:
            rows.append(f"| {label} | {u[key]:.3f} m | — | ≤ {need:.2f} m | {'yes' if u[key] <= need else 'no'} |")
    d = res.get("distance_error_cm")
    if d:
        rows.append(f"| filtered distance RMSE (all pairs and frames) | {d['rmse']:.1f} cm | — | ≤ 4 cm | "
                    f"{'yes' if d['rmse'] <= 4.0 else 'no'} |")
    return ["## Against the targets", "",
            "| target | UIP vs IMU only / figure | 95 % interval over resampled test clips | target | met |",
            "|---|---|---|---|---|"] + rows + ["",
            "The interval resamples the test clips with replacement, the same clips for both models, 2,000 times "
            "(`report.paired_interval`): how far the change could move with another draw of clips like these. It "
            "does not cover the training's own randomness, which stage 2 holds fixed (same start, windows and "
            "dropout masks).", ""]


def groups_section(models: dict, val: dict | None) -> list[str]:
    """SIP and position error per source content (`evaluate.group_figures`), test and validation."""
    out = []
    kinds = [k for k in ("uip", "no_gcn", "imu_only") if k in models and "groups" in models[k]]
    for title, ms in (("Test", models), ("Validation (held out of training by whole groups)", (val or {}).get("models", {}))):
        ks = [k for k in kinds if k in ms and "groups" in ms[k]]
        if not ks:
            continue
        groups = ms[ks[0]]["groups"]
        out += [f"{title}, per source content: SIP error (°) / position error (cm):", "",
                "| content | clips | frames | " + " | ".join(NAMES[k].split(" (")[0] for k in ks) + " |",
                "|---" * (len(ks) + 3) + "|"]
        for g, first in groups.items():
            out.append(f"| {g} | {first['clips']} | {first['frames']:,} | " + " | ".join(
                f"{ms[k]['groups'][g]['sip_err_deg']:.1f} / {ms[k]['groups'][g]['pos_err_cm']:.1f}" for k in ks) + " |")
        out.append("")
    return (["## Per source content", ""] + out) if out else []


def translation_section(models: dict) -> list[str]:
    """Translation error per source content (test), and UIP's with one input made true
    (`evaluate.translation_sources_row`): where the path goes wrong, and why."""
    kinds = [k for k in ("uip", "no_gcn", "imu_only") if k in models and "groups" in models[k]]
    if not kinds or "trans_err_2m_m" not in next(iter(models[kinds[0]]["groups"].values())):
        return []
    out = ["## Translation", "", "Test, per source content: translation error over 2 m / 5 m of travel (m; "
           "a content with no 5 m of travel in one clip has none):", "",
           "| content | " + " | ".join(NAMES[k].split(" (")[0] for k in kinds) + " |", "|---" * (len(kinds) + 1) + "|"]
    for g in models[kinds[0]]["groups"]:
        out.append(f"| {g} | " + " | ".join(" / ".join(fmt(models[k]["groups"][g][key], 2) for key in ("trans_err_2m_m", "trans_err_5m_m"))
                                            for k in kinds) + " |")
    out.append("")
    src = models.get("uip", {}).get("translation_sources")
    if src:
        labels = {"predicted": "as predicted", "true_contacts": "true foot contacts",
                  "true_height": "true height", "true_root_velocity": "true root velocity, no stance foot"}
        out += ["UIP's path with one of its inputs true (`evaluate.translation_sources_row`, same integrator):", "",
                "| UIP with | 2 m (m) | 5 m (m) |", "|---|---|---|"]
        out += [f"| {labels.get(n, n)} | {fmt(r['trans_err_2m_m'], 3)} | {fmt(r['trans_err_5m_m'], 3)} |" for n, r in src.items()]
        out.append("")
    return out


def noise_plot(models: dict, path: Path) -> bool:
    """docs/images/pose-noise-gain.svg: UIP's SIP and position error change against IMU only
    at each distance-noise scale (paper Fig. 9), from the robustness rows. A hand-written SVG:
    two polylines need no plotting library in the test environment."""
    u, i = models.get("uip", {}).get("robustness", {}), models.get("imu_only", {}).get("robustness", {})
    ks = sorted(float(n[len("noise_x"):]) for n in u if n.startswith("noise_x") and n in i)
    if len(ks) < 2:
        return False
    series = {key: [rel(u[f"noise_x{k:g}"][key], i[f"noise_x{k:g}"][key]) for k in ks] for key in ("sip_err_deg", "pos_err_cm")}
    values = [0.0] + [x for v in series.values() for x in v]
    lo, hi = 5 * (min(values) // 5), max(5.0, 5 * -(-max(values) // 5))
    w, h, m = 480, 300, 50
    sx = lambda k: m + (w - 2 * m) * k / ks[-1]  # noqa: E731
    sy = lambda v: m + (h - 2 * m) * (hi - v) / (hi - lo)  # noqa: E731
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
             f'<rect width="{w}" height="{h}" fill="white"/>',
             f'<line x1="{m}" y1="{sy(0):.1f}" x2="{w - m}" y2="{sy(0):.1f}" stroke="#888"/>',
             f'<line x1="{m}" y1="{m}" x2="{m}" y2="{h - m}" stroke="#888"/>',
             f'<text x="{w / 2}" y="{h - 12}" text-anchor="middle">distance noise scale K (× the simulated measured error)</text>',
             f'<text x="14" y="{h / 2}" transform="rotate(-90 14 {h / 2})" text-anchor="middle">UIP vs IMU only (%)</text>']
    for v in range(int(lo), int(hi) + 1, 5):
        parts.append(f'<text x="{m - 6}" y="{sy(v) + 4:.1f}" text-anchor="end">{v:+d}</text>')
    for k in ks:
        parts.append(f'<text x="{sx(k):.1f}" y="{h - m + 16}" text-anchor="middle">{k:g}</text>')
    for (key, label), color in zip((("sip_err_deg", "SIP error"), ("pos_err_cm", "position error")), ("#1f77b4", "#d62728")):
        pts = " ".join(f"{sx(k):.1f},{sy(v):.1f}" for k, v in zip(ks, series[key]))
        parts.append(f'<polyline points="{pts}" fill="none" stroke="{color}" stroke-width="2"/>')
        parts += [f'<circle cx="{sx(k):.1f}" cy="{sy(v):.1f}" r="3" fill="{color}"/>' for k, v in zip(ks, series[key])]
        y = m - 30 + (14 if key == "pos_err_cm" else 0)
        parts.append(f'<text x="{w - m}" y="{y}" text-anchor="end" fill="{color}">{label}</text>')
    parts.append("</svg>")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(parts) + "\n")
    return True


ANALYSIS_BEGIN, ANALYSIS_END = "<!-- analysis: written by hand, kept by train.report -->", "<!-- /analysis -->"


def previous_analysis(path: Path) -> str:
    """The hand-written discussion in the current page, so that re-rendering the tables keeps it."""
    text = path.read_text() if path.is_file() else ""
    if ANALYSIS_BEGIN not in text or ANALYSIS_END not in text:
        return ""
    return text.split(ANALYSIS_BEGIN, 1)[1].split(ANALYSIS_END, 1)[0].strip("\n")


def render(res: dict, onnx: dict | None, runs: Path, out_path: Path, stage1: Path | None = None,
           scratch: dict | None = None, val: dict | None = None) -> str:
    models = res["models"]
    out = ["# Pose model results", "",
           "Test split of `../shared/data/mocap` (`splits.json`: Bandai Namco dataset-1 and the CMU ASF/AMC subjects 01-03, "
           "never seen in training), simulated and fused by the live pipeline exactly as the training data "
           f"(`docs/dataset.md`): {res['clips']} clips, {models[next(iter(models))]['frames']:,} frames at 60 Hz. "
           f"Runner: {res['runner']}. Convention: {res['convention']} (the reference evaluator's; metric definitions in "
           "`train/metrics.py`, after `../shared/reference.md`).", "",
           "Made by:", "",
           "    python -m train.dataset                               # train and test shards",
           "    python -m train.dataset --perturb nlos_bias=0.1       # test shards of the NLOS-bias UWB variant",
           "    python -m train.train --config train/configs/full.py  # stage 1 (IMU only), then stage 2 (all three)"
           " and each model's output low-pass",
           "    python -m train.export --runs train/runs/refine --models uip --out public/models",
           "    R=\"--runs train/runs/refine --robustness --frontier 0 --variant nlos_bias=train/data/test-nlos_bias-0.1\"",
           "    python -m train.evaluate $R --models uip --json uip.json",
           "    python -m train.evaluate $R --models imu_only,no_gcn --json baselines.json",
           "    python -m train.evaluate --runs train/runs/refine --validation --models uip,no_gcn,imu_only --json val.json",
           "    python -m train.evaluate --model public/models --models uip --json onnx.json   # the shipped file",
           "    python -m train.report docs/results/pose.json --merge uip.json baselines.json --onnx onnx.json --val val.json", ""]
    out += ["## Overall (Table 2 style)", ""] + table(models, None, True) + [""]
    if any("pose_smoothing" in m for m in models.values()):
        out += ["Each model with its output low-pass (below; α " + ", ".join(
            f"{NAMES[k].split(' (')[0]} {models[k].get('pose_smoothing', 0.0):.2f}" for k in ("uip", "no_gcn", "imu_only")
            if k in models) + ")" + "".join(
            f"; {NAMES[k].split(' (')[0]}'s leaf positions with their distance correction low-passed, factor "
            f"{models[k]['leaf_smoothing']:.2f}" for k in models if models[k].get("leaf_smoothing")) + ".", ""]
    gt = next(iter(models.values()))
    if "jitter_gt_km_s3" in gt:
        out += [f"The ground truth's own jitter (same joints, same formula): {gt['jitter_gt_km_s3']:.3f} km/s³ overall, "
                f"{gt['acc_le_1']['jitter_gt_km_s3']:.3f} on the slow clips and {gt['acc_gt_1']['jitter_gt_km_s3']:.3f} on the fast ones.", ""]
    if "distance_error_cm" in res:
        d = res["distance_error_cm"]
        out += [f"The distances the models read (the pipeline's filtered distances: the normalised input × its "
                f"normaliser, against the true sensor distances, all pairs and frames): mean |error| {d['mean_abs']:.1f} cm, "
                f"RMSE {d['rmse']:.1f} cm, mean {d['mean']:+.1f} cm"
                + "".join(f"; {label} {d[k]['rmse']:.1f} cm RMSE, mean {d[k]['mean']:+.1f} cm ({100 * d[k]['n'] / d['n']:.0f} % of pair-frames)"
                          for k, label in (("los", "in line of sight"), ("nlos", "occluded")) if d.get(k))
                + ".", ""]
    out += ["## Split by the clip's mean acceleration", "", "Mean |a| ≤ 1 m/s² (slow):", ""] + table(models, "acc_le_1", False)
    out += ["", "Mean |a| > 1 m/s² (fast):", ""] + table(models, "acc_gt_1", False) + [""]
    out += groups_section(models, val)
    out += translation_section(models)

    if "uip" in models and "imu_only" in models:
        u, i = models["uip"], models["imu_only"]
        out += targets_section(res, u, i)
        if "no_gcn" in models:
            g = models["no_gcn"]
            out += [f"Ablation: distances into the LSTM without the GCN change the position error by "
                    f"{rel(g['pos_err_cm'], i['pos_err_cm']):+.2f} % and the jitter by {rel(g['jitter_km_s3'], i['jitter_km_s3']):+.2f} % "
                    f"against IMU only; the DA-GCN on top (UIP) by {rel(u['pos_err_cm'], g['pos_err_cm']):+.2f} % and "
                    f"{rel(u['jitter_km_s3'], g['jitter_km_s3']):+.2f} % against that.", ""]

    if scratch and "uip" in scratch["models"] and "imu_only" in scratch["models"]:
        sm = scratch["models"]
        out += ["## Trained from scratch instead", "",
                "The same three networks (UIP with the paper's DA-GCN, reading orientations and 1/(1+d) edges, no "
                "correction of the LSTM's estimate), each trained from its own random init for stage 1's steps "
                f"(`--models=uip,no_gcn --then=` beside stage 1; `{scratch.get('file', 'pose-scratch.json')}`):", ""]
        out += table(sm, None, True) + [""]
        out += ["| from scratch, vs IMU only | SIP error | position error | jitter |", "|---|---|---|---|"]
        for kind in ("uip", "no_gcn"):
            if kind in sm:
                out.append(f"| {NAMES[kind]} | " + " | ".join(f"{rel(sm[kind][k], sm['imu_only'][k]):+.1f} %"
                                                           for k in ("sip_err_deg", "pos_err_cm", "jitter_km_s3")) + " |")
        out.append("")

    out += smoothing_section(models, runs)

    rob = {k: m["robustness"] for k, m in models.items() if "robustness" in m}
    if rob:
        names = list(next(iter(rob.values())))
        out += ["## Robustness (`--robustness`)", "",
                "Distance noise scaled ×K about the truth (paper Fig. 9; ×0: the true distances), 10 % of UWB rounds dropped, one limb node "
                "without UWB (its five distances NaN, each clip a different node), and every node's heading drifting "
                "at K °/s, each its own way (the IMU features only: UWB does not drift); definitions in "
                "`train/evaluate.py`.", "",
                "| model | perturbation | SIP err (°) | pos err (cm) | jitter (km/s³) | trans err 2 m (m) |", "|---|---|---|---|---|---|"]
        for kind, r in rob.items():
            for name in names:
                m = r[name]
                out.append(f"| {NAMES[kind]} | {name} | {fmt(m['sip_err_deg'], 2)} | {fmt(m['pos_err_cm'], 2)} | "
                           f"{fmt(m['jitter_km_s3'], 3)} | {fmt(m.get('trans_err_2m_m'), 3)} |")
        out.append("")
        plot = out_path.parent.parent / "images" / "pose-noise-gain.svg"
        if noise_plot(models, plot):
            out += ["UIP against IMU only as the distance noise grows (paper Fig. 9; the noise_x rows above):", "",
                    f"![UIP vs IMU only by distance noise](../images/{plot.name})", ""]

    analysis = previous_analysis(out_path)
    if analysis:
        out += [ANALYSIS_BEGIN, analysis, ANALYSIS_END, ""]

    if "uip" in models and models["uip"].get("train") and not onnx:
        out += ["## The shipped ONNX file", "",
                "UIP's rows above are `public/models/uip.onnx` itself, streamed through onnxruntime (8 frames per call, "
                "state fed back, as the browser worker does):", "",
                "    python -m train.evaluate --model public/models --json OUT.json", "",
                "reproduces them (add `--robustness` for the perturbation rows). The export checks onnxruntime against "
                "PyTorch on a train clip (< 1e-4 required; `npm test` repeats it on a tiny model).", ""]
    if onnx and "uip" in onnx["models"] and "uip" in models:
        o, p = onnx["models"]["uip"], models["uip"]
        worst = max(abs(rel(o[k], p[k])) for k, _, _ in METRICS + TRANS)
        out += ["## The shipped ONNX file", "",
                "    python -m train.evaluate --model public/models --models uip --json OUT.json", "",
                f"streams the test split through `public/models/uip.onnx` with onnxruntime (8 frames per call, state fed back, "
                f"as the browser worker does). Largest relative difference to the PyTorch row above over the six figures: "
                f"{worst:.3f} %.", ""] + table({"uip": o}, None, True) + [""]

    walls = []
    stages = [("stage 1: " + NAMES["imu_only"] + ", from scratch", stage1, "imu_only")] if stage1 else []
    stages += [("stage 2: " + NAMES[kind] + ", from stage 1", runs / kind, kind) for kind in ("uip", "no_gcn", "imu_only")]
    for label, run, kind in stages:
        f = run / "wall_time.json"
        if f.is_file():
            w = json.loads(f.read_text())
            walls.append(f"| {label} | {w['steps']:,} | {w['wall_s'] / 60:.1f} min | {w['s_per_step']:.2f} s | {w['device']}, {w['threads']} thread(s) |")
        elif kind in models and models[kind].get("train"):
            t = models[kind]["train"]  # an exported model evaluated without its run dir: what its sidecar records
            walls.append(f"| {NAMES[kind]} | checkpoint of step {t['step']:,} (best validation loss {t['best_val_loss']:.4f}) | — | — | see the analysis |")
    if walls:
        out += ["## Training", "",
                "One command trains all three on the same data and code paths (`train/train.py`), seed 1337, checkpoints and "
                "resume in `train/runs/<name>/<model>/`: stage 1 trains IMU only from scratch (`configs/full.py`), stage 2 "
                "continues every model from stage 1's last checkpoint with the same windows, heading errors and dropout "
                "masks (`configs/refine.py`; UIP's DA-GCN and the distance inputs start at zero, `model.warm_start`). "
                "Wall time as measured by the run (this 2-core machine, shared with other work during the run; when "
                "the stage-2 rows overlap, they ran side by side, `train/README.md`):", "",
                "| model | steps | wall time | per step | device |", "|---|---|---|---|---|"] + walls + [""]
    return "\n".join(out)


FILTER_NAMES = {"body": "one distance EKF over the whole body", "pairs": "one distance EKF per node pair"}


def render_card(res: dict, runs: Path, sidecar: dict, stage1: Path | None = None) -> str:
    """public/models/model-card.md: what the shipped model is, on what data, under which terms, how good."""
    u = res["models"]["uip"]
    i = res["models"].get("imu_only")
    w = json.loads((runs / "uip" / "wall_time.json").read_text()) if (runs / "uip" / "wall_time.json").is_file() else None
    w1 = json.loads((stage1 / "wall_time.json").read_text()) if stage1 and (stage1 / "wall_time.json").is_file() else None
    if w and w1:  # two stages: the steps and time of both
        w = {"steps": w1["steps"] + w["steps"], "wall_s": w1["wall_s"] + w["wall_s"],
             "how": f"{w1['steps']:,} steps of IMU only, then {w['steps']:,} as UIP from them"}
    elif w:
        w = {**w, "how": f"{w['steps']:,} steps"}
    gcn = ("a distance-aware GCN branch that corrects the LSTM's positions to the distances"
           if sidecar.get("model_args", {}).get("gcn_prior") else "a distance-aware GCN branch")
    limbs = (" The spine is swung towards the head node's position, hips and shoulders then follow the leaf "
             "positions in closed form, knees and elbows the nodes' own orientations (`model.AnalyticLimbs`)." if sidecar.get("model_args", {}).get("limb_ik", 0) > 0 else "")
    lines = [
        "# Model card: `uip.onnx`", "",
        f"The Ultra Inertial Poser network (paper §3.3; `train/model.py`): an LSTM branch and {gcn} "
        "give the five leaf sensors' positions, fused by each leaf's own acceleration (Eq. 8); a kinematics "
        "decoder gives 15 reduced joints' local rotations (6D), the root velocity and foot contacts; translation "
        f"is integrated from contacts and velocity.{limbs} Causal, streaming: one ONNX step takes any number of frames "
        "with its recurrent state in and out (`uip.json` lists inputs, outputs and state).", "",
        "| | |", "|---|---|",
        f"| parameters | {sidecar['params']:,} |",
        f"| input | 87 values per frame at {sidecar['fps']} Hz from `uip_fusion::features` (6 root-frame accelerations, "
        "6 root-frame orientations, 15 distances over the T-pose head-pelvis distance at the entered body height; NaN = not measured) |",
        "| output | 24 SMPL-order local joint rotations (quaternions), pelvis position, foot contact probabilities |",
        f"| ONNX | opset {sidecar['opset']}, onnxruntime-web wasm backend in the app |",
        f"| low-passes | α = {sidecar.get('model_args', {}).get('leaf_smoothing', 0.0):.2f} per frame on the distances' "
        "correction of the leaf positions (what the decoder and the limbs read), "
        f"α = {sidecar.get('model_args', {}).get('pose_smoothing', 0.0):.2f} on the output joint "
        "rotations, both in the file (chosen on validation clips, `train/smoothing.py`) |",
        f"| training | `python -m train.train --config train/configs/full.py` ({w['how']}, "
        f"{w['wall_s'] / 60:.0f} min on a 2-core CPU, seed 1337) |" if w else
        f"| training | `python -m train.train --config train/configs/full.py` (seed 1337; this file is the best-validation "
        f"checkpoint, step {sidecar['train']['step']:,}) |" if sidecar.get("train") else
        "| training | `python -m train.train --config train/configs/full.py` |",
        f"| git | {sidecar.get('git')} |", "",
        "## Data and licence", "",
        "Trained on the **train split** of `../shared/data/mocap` (`splits.json`): Bandai Namco Research Motion "
        "Dataset 2 (**CC BY-NC 4.0**) and the CMU Graphics Lab BVH release (CMU terms: free for all uses, no resale), "
        "retargeted onto the CC0 canonical body and augmented (mirror, speed, height, time reversal), worn by six simulated nodes (LSM6DS noise, DW1000 ranging, BLE "
        f"link) and fused by the app's own pipeline with {FILTER_NAMES[sidecar.get('distance_filter', 'pairs')]} "
        "(`docs/dataset.md`; the sidecar's `distance_filter`, which the app then runs too). "
        "No SMPL model data was used or is shipped.", "",
        "**Because the training data includes CC BY-NC 4.0 material, the trained weights are for non-commercial "
        "use only.** The code that trains them is ours (MIT OR Apache-2.0); a model trained on data with other "
        "terms carries those terms instead.", "",
        "## Results on the test split", "",
        f"Held-out clips (Bandai dataset-1, CMU ASF/AMC subjects 01-03), {u['frames']:,} frames; full tables with "
        "the baselines, the acceleration split and robustness in `docs/results/pose.md`.", "",
        "| model | SIP err (°) | angle err (°) | pos err (cm) | jitter (km/s³) | trans err 2 m (m) |", "|---|---|---|---|---|---|",
        f"| UIP (this file) | {u['sip_err_deg']:.2f} | {u['angle_err_deg']:.2f} | {u['pos_err_cm']:.2f} | {u['jitter_km_s3']:.3f} | {u['trans_err_2m_m']:.3f} |",
    ]
    if i:
        lines.append(f"| IMU only (baseline) | {i['sip_err_deg']:.2f} | {i['angle_err_deg']:.2f} | {i['pos_err_cm']:.2f} | {i['jitter_km_s3']:.3f} | {i['trans_err_2m_m']:.3f} |")
    lines += ["", "## Limits", ""]
    if i:
        names = {"sip_err_deg": "SIP error", "pos_err_cm": "position error", "jitter_km_s3": "jitter"}
        better = [n for k, n in names.items() if u[k] < i[k]]
        worse = [n for k, n in names.items() if u[k] >= i[k]]
        def listed(xs):
            return xs[0] if len(xs) == 1 else ", ".join(xs[:-1]) + " and " + xs[-1]
        if worse:
            lines.append(f"- On this simulated test split it does **not** beat the IMU-only baseline on {listed(worse)}"
                         + (f" (it does on {listed(better)})" if better else "")
                         + "; `docs/results/pose.md` says by how much and why.")
        else:
            lines.append("- It beats the IMU-only baseline on SIP error, position error and jitter on this simulated test "
                         "split, by less than the paper's real-data margins; `docs/results/pose.md` has the figures."
                         + (" Its jitter margin is its output low-pass's: with the same low-pass IMU only would jitter "
                            "as little." if u.get("pose_smoothing", 0.0) > (i.get("pose_smoothing", 0.0)) else ""))
    lines += [
              "- Trained and tested on simulated sensors (real mocap, simulated IMU/UWB); not yet on real hardware.",
              "- The root translation drifts (see the translation errors); the pose is what this model is for.",
              "- One body model (the canonical CC0 body, scaled by height 1.5-2.0 m in training).", ""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", type=Path)
    ap.add_argument("--merge", type=Path, nargs="*", default=[])
    ap.add_argument("--onnx", type=Path)
    ap.add_argument("--runs", type=Path, default=REPO / "train/runs/refine", help="stage 2 runs (<model>/wall_time.json)")
    ap.add_argument("--stage1", type=Path, default=REPO / "train/runs/full/imu_only", help="stage 1 run (wall_time.json)")
    ap.add_argument("--scratch", type=Path, help="evaluate JSON of the three models trained from scratch")
    ap.add_argument("--val", type=Path, help="evaluate JSON on the validation clips (--validation), for the per-content tables")
    ap.add_argument("--out", type=Path, default=REPO / "docs/results/pose.md")
    ap.add_argument("--card", type=Path, default=REPO / "public/models/model-card.md", help="model card of the shipped model")
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if a.merge:
        parts = [json.loads(p.read_text()) for p in a.merge]
        merged = {**parts[0], "models": {k: v for p in parts for k, v in p["models"].items()}}
        if any(p["clips"] != merged["clips"] or p["shards"] != merged["shards"] for p in parts):
            raise SystemExit("--merge: the files were evaluated on different shards")
        merged["runner"] = "; ".join(f"{k}: {p['runner']} ({p['source']})" for p in parts for k in p["models"])
        a.results.write_text(dumps(merged))
    res = json.loads(a.results.read_text())
    onnx = json.loads(a.onnx.read_text()) if a.onnx else None
    scratch = None
    if a.scratch:
        scratch = {**json.loads(a.scratch.read_text()), "file": a.scratch.name}
    stage1 = a.stage1 if a.stage1.is_dir() else None
    val = json.loads(a.val.read_text()) if a.val else None
    a.out.write_text(render(res, onnx, a.runs, a.out, stage1, scratch, val) + "\n")
    print(f"wrote {a.out}")
    sidecar = a.card.parent / "uip.json"
    if "uip" in res["models"] and sidecar.is_file():
        a.card.write_text(render_card(res, a.runs, json.loads(sidecar.read_text()), stage1) + "\n")
        print(f"wrote {a.card}")


if __name__ == "__main__":
    main()
