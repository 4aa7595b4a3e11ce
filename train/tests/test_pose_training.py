"""Config parsing, a tiny end-to-end run (loss falls, checkpoint, resume), export + ONNX
parity, and evaluation through both runners. Data: the synthetic code-path fixture."""

import json

import numpy as np
import pytest
import torch

from train import evaluate, export, smoothing, train
from train.model import ModelConfig, UIPModel
from train.shards import Clip, ShardError, WindowSampler, load_split, source_group, split_train_val
from train.tests.synthetic import write_synthetic_split

TINY_ARGS = ["--hidden=32", "--gcn_hidden=16", "--gcn_blocks=1", "--seq_len=48", "--batch_size=4",
             "--log_interval=1", "--val_fraction=0.3", "--eval_windows=4", "--dropout=0.0"]


def test_sampler_keeps_clips_shorter_than_a_window(tmp_path):
    d = write_synthetic_split(tmp_path / "train", clips=3, frames=150, seed=4)
    long, short, tiny = load_split(d)
    short.data = {k: v[:70] for k, v in short.data.items()}
    tiny.data = {k: v[:40] for k, v in tiny.data.items()}
    s = WindowSampler([long, short, tiny], seq_len=96, batch_size=2, seed=0, short_len=48)
    assert (len(s.long), len(s.short), s.skipped, s.frames) == (1, 1, 1, long.frames + 70)
    lengths = [s.sample()["model_input"].shape[1] for _ in range(60)]
    assert set(lengths) == {96, 48}
    # short batches in the ratio of their frames, within sampling noise
    assert abs(lengths.count(48) / len(lengths) - 70 / s.frames) < 0.2


def test_config_overrides_and_rejections(tmp_path):
    f = tmp_path / "c.py"
    f.write_text("batch_size = 8  # comment\nlr = 1\nmodels = 'uip'\n")
    cfg = train.parse_config(["--config", str(f), "--epochs=3", "--dist_lambda=0.02", "--lr_decay=0.5"])
    assert (cfg.batch_size, cfg.lr, cfg.models, cfg.epochs, cfg.dist_lambda) == (8, 1.0, "uip", 3, 0.02)
    with pytest.raises(SystemExit, match="unknown config key"):
        train.parse_config(["--batchsize=8"])
    with pytest.raises(SystemExit, match="not a int"):
        train.parse_config(["--epochs=three"])
    with pytest.raises(ValueError):
        train.parse_config(["--models=uip,pip"])
    f.write_text("typo_key = 1\n")
    with pytest.raises(SystemExit, match="unknown config key"):
        train.parse_config([f"--config={f}"])


def test_loader_and_validation_split(tmp_path):
    d = write_synthetic_split(tmp_path / "train", clips=4, frames=100, seed=3)
    clips = load_split(d)
    assert len(clips) == 4 and clips[0].data["model_input"].shape[1] == 87
    tr, va = split_train_val(clips, 0.25, seed=0)
    assert len(va) == 1 and not {c.name for c in tr} & {c.name for c in va}
    (d / "meta.json").write_text(json.dumps({"format": 2, "fps": 60}))
    with pytest.raises(ShardError, match="format 2"):
        load_split(d)



def test_validation_holds_out_whole_groups():
    assert source_group("bandai-namco.tar.xz/bandai-namco/dataset-2/dataset-2_wave-left-hand_elderly_017.bvh") \
        == "bandai-namco:dataset-2/wave-left-hand_elderly"
    assert source_group("cmu-bvh.tar.xz/cmu-bvh/subjects/05/05_01.bvh") == "cmu:05"
    assert source_group("cmu-bvh-extra.tar.xz/cmu-bvh-extra/subjects/05/05_10.bvh") == "cmu:05"
    assert source_group("cmu-bvh.tar.xz/cmu-bvh/salsa-indian-martial/salsa/03.bvh") == "cmu-bvh/salsa-indian-martial/salsa"
    names = [f"bandai-namco.tar.xz/bandai-namco/dataset-2/dataset-2_{c}_{s}_{k:03d}.bvh"
             for c in ("walk", "run", "wave-left-hand") for s in ("normal", "elderly", "active", "feminine")
             for k in range(20)]
    names += [f"cmu-bvh.tar.xz/cmu-bvh/subjects/{p:02d}/{p:02d}_{k:02d}.bvh" for p in range(5, 14) for k in range(4)]
    names += [f"cmu-bvh-extra.tar.xz/cmu-bvh-extra/subjects/{p:02d}/{p:02d}_{k + 20:02d}.bvh" for p in (5, 6) for k in range(3)]
    clips = [Clip(n, {}) for n in names]
    for seed in range(5):
        tr, va = split_train_val(clips, 0.1, seed=seed)
        g_tr, g_va = {source_group(c.name) for c in tr}, {source_group(c.name) for c in va}
        assert g_va and not g_tr & g_va, "a group on both sides"
        assert {g.split(":")[0] for g in g_va} == {"bandai-namco", "cmu"}, "every source family is validated"
        assert 0.08 <= len(va) / len(clips) <= 0.25


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """Trains a tiny UIP for 30 steps on two real clips (a third one validates): the
    dataset builder imports, simulates and fuses the first three clips of the train split
    of ../shared/data/mocap, as for the full training."""
    root = tmp_path_factory.mktemp("run")
    from train import dataset
    dataset.main(["--splits", "train", "--limit", "3", "--out", str(root / "shards"), "--workers", "1"])
    data = root / "shards" / "train"
    args = TINY_ARGS + [f"--data_dir={data}", f"--out_dir={root / 'runs'}", "--name=tiny", "--models=uip",
                        "--epochs=1", "--steps_per_epoch=30"]
    (run_dir,) = train.main(args)
    return root, data, run_dir, args


def test_tiny_run_loss_falls_and_checkpoints(tiny_run):
    root, _, run_dir, _ = tiny_run
    lines = [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()]
    losses = [r["loss"] for r in lines if "loss" in r]
    assert len(losses) == 30
    assert np.mean(losses[-5:]) < 0.7 * np.mean(losses[:5]), losses
    ck = torch.load(run_dir / "ckpt.pt", weights_only=False)
    assert ck["step"] == 30 and np.isfinite(ck["best_val_loss"])
    assert ck["config"]["models"] == "uip" and ck["model_args"]["hidden"] == 32 and "git" in ck
    assert (run_dir / "best.pt").is_file()
    wall = json.loads((run_dir / "wall_time.json").read_text())
    assert wall["steps"] == 30 and wall["wall_s"] > 0


def test_resume_continues_from_the_checkpoint(tiny_run, capsys):
    _, _, run_dir, args = tiny_run
    train.main([a for a in args if not a.startswith("--epochs")] + ["--epochs=2", "--best_by_val=false"])
    assert "resuming from step 30" in capsys.readouterr().out
    assert torch.load(run_dir / "ckpt.pt", weights_only=False)["step"] == 60
    assert torch.load(run_dir / "best.pt", weights_only=False)["step"] == 60  # the last validated step, whatever its loss
    with pytest.raises(SystemExit, match="trained with"):
        train.main(args + ["--hidden=16"])  # a different model in the same run dir is refused


def test_export_onnx_parity_and_sidecar(tiny_run, tmp_path):
    _, data, run_dir, _ = tiny_run
    ck = torch.load(run_dir / "best.pt", weights_only=False)
    model = UIPModel(ModelConfig(**ck["model_args"]))
    model.load_state_dict(ck["model"])
    path = export.export_model(model, tmp_path)
    x = load_split(data)[0].data["model_input"][:40].copy()
    x[20:, 72] = np.nan  # a missing distance on the way
    assert export.parity(model, path, x) < 1e-4
    side = json.loads(path.with_suffix(".json").read_text())
    assert side["model"] == "uip" and side["opset"] >= 17 and "non-commercial" in side["licence"]
    assert [s["name"] for s in side["state"]] == list(model.state_spec(1))
    assert side["state"][0]["shape"] == [2, 1, 32] and side["input"]["shape"] == [1, "frames", 87]  # (layers, batch, hidden)


@pytest.mark.parametrize("kind,extra", [("imu_only", {}), ("no_gcn", {}),
                                        ("uip", {"gcn_prior": True, "corr_smoothing": 0.8, "decoder_distances": False,
                                                 "pose_smoothing": 0.3}),
                                        ("imu_only", {"pose_smoothing": 0.3}),
                                        ("uip", {"gcn_prior": True, "geo_steps": 3, "limb_ik": 1.0, "pose_smoothing": 0.3})])
def test_baselines_export_with_parity(kind, extra, tmp_path):
    """The baselines, and UIP as stage 2 trains it and smoothing.py sets it (correction and
    output low-passed, their states exported)."""
    torch.manual_seed(0)
    model = UIPModel(ModelConfig(kind=kind, hidden=16, layers=2, **extra))
    path = export.export_model(model, tmp_path)
    x = np.random.default_rng(0).normal(size=(15, 87)).astype(np.float32)
    assert export.parity(model, path, x) < 1e-4


def test_evaluate_checkpoint_and_onnx_agree(tiny_run, tmp_path):
    _, data, run_dir, _ = tiny_run
    out = tmp_path / "res.json"
    ref = evaluate.main(["--runs", str(run_dir.parent), "--shards", str(data), "--models", "uip", "--max-clips", "1",
                         "--robustness", "--frontier", "0,0.5", "--json", str(out)])
    m = json.loads(out.read_text())["models"]["uip"]
    assert m["pose_smoothing"] == 0.0 and set(m["frontier"]) == {"0.0", "0.5"}  # as trained, and each factor instead
    for k in evaluate.PAIRED:
        assert m["frontier"]["0.0"][k] == pytest.approx(m[k], rel=1e-9)
    assert m["frontier"]["0.5"]["jitter_km_s3"] < 0.8 * m["jitter_km_s3"]
    for k in ("sip_err_deg", "angle_err_deg", "pos_err_cm", "jitter_km_s3", "trans_err_2m_m", "trans_err_5m_m"):
        assert k in m
    assert np.isfinite(m["pos_err_cm"]) and set(m["robustness"]) >= {"noise_x3", "rounds_dropped_10pct", "node_distances_missing",
                                                                      "true_leaf_positions"}
    assert np.isfinite(m["robustness"]["true_leaf_positions"]["sip_err_deg"])
    assert "groups" in m and sum(g["clips"] for g in m["groups"].values()) == m["clips"]
    d = json.loads(out.read_text())["distance_error_cm"]  # the distances the model read, against the truth
    assert d["mean_abs"] > 0 and d["rmse"] >= d["mean_abs"] and abs(d["mean"]) <= d["mean_abs"]
    for k in evaluate.PAIRED:  # the per-clip sums and counts give back the overall figure
        total, count = np.sum([c[k] for c in m["per_clip"]], axis=0)
        assert total / count == pytest.approx(m[k], rel=1e-9)
    ck = torch.load(run_dir / "best.pt", weights_only=False)
    model = UIPModel(ModelConfig(**ck["model_args"]))
    model.load_state_dict(ck["model"])
    export.export_model(model, tmp_path / "onnx")
    onnx = evaluate.main(["--model", str(tmp_path / "onnx"), "--shards", str(data), "--models", "uip", "--max-clips", "1"])
    for k in ("sip_err_deg", "pos_err_cm", "jitter_km_s3"):
        assert onnx["models"]["uip"][k] == pytest.approx(ref["models"]["uip"][k], abs=1e-3)
    smooth = UIPModel(ModelConfig(**{**ck["model_args"], "pose_smoothing": 0.5}))  # as train.smoothing leaves it
    smooth.load_state_dict(ck["model"])
    export.export_model(smooth, tmp_path / "onnx_smooth")
    onnx = evaluate.main(["--model", str(tmp_path / "onnx_smooth"), "--shards", str(data), "--models", "uip", "--max-clips", "1"])
    assert onnx["models"]["uip"]["pose_smoothing"] == 0.5
    for k in ("sip_err_deg", "pos_err_cm", "jitter_km_s3"):
        assert onnx["models"]["uip"][k] == pytest.approx(m["frontier"]["0.5"][k], abs=1e-3)


def test_branch_errors_of_the_tiny_run(tiny_run):
    """train.branches: per-branch leaf errors on the run's own validation windows; the fused
    positions are the gate's mix of the two branches, so their error is at most the two branches' summed."""
    from train.branches import branch_errors
    _, data, run_dir, _ = tiny_run
    res = branch_errors(str(run_dir / "best.pt"), str(data))
    assert res["windows"] > 0 and set(res) >= {"p_lstm", "p_gcn", "p_fused", "gate"}
    # in cm: head-pelvis units times the wearer's head-pelvis distance (0.4-1.0 m on any adult)
    assert 40 * res["p_lstm"]["mean"] < res["p_lstm"]["mean_cm"] < 100 * res["p_lstm"]["mean"]
    assert res["p_fused"]["mean"] <= res["p_lstm"]["mean"] + res["p_gcn"]["mean"] + 1e-6
    assert 0.0 <= res["gate"]["gcn_only"] <= 1.0 and len(res["p_gcn"]["per_leaf"]) == 5
    true = branch_errors(str(run_dir / "best.pt"), str(data), true_distances=True)
    assert true["p_lstm"]["mean"] == pytest.approx(res["p_lstm"]["mean"], abs=1e-7)  # UIP's LSTM reads no distances
    assert true["p_gcn"]["mean"] != pytest.approx(res["p_gcn"]["mean"], abs=1e-6)  # its GCN does


def test_two_stage_training_warm_starts_stage_two_from_stage_one(tiny_run, tmp_path, capsys):
    """full.py's shape in miniature: stage 1 trains IMU only, its `then` config trains UIP
    warm-started from stage 1's best checkpoint (the GCN new, at new_lr_scale)."""
    _, data, _, _ = tiny_run
    tiny = {a[2:].split("=")[0]: a.split("=", 1)[1] for a in TINY_ARGS}
    common = "\n".join(f"{k} = {v!r}" if not v.replace(".", "").isdigit() else f"{k} = {v}" for k, v in tiny.items())
    common += f"\ndata_dir = {str(data)!r}\nout_dir = {str(tmp_path / 'runs')!r}\nepochs = 1\n"
    stage2 = tmp_path / "stage2.py"
    stage2.write_text(common + f"name = 'two'\nmodels = 'uip,imu_only'\ngcn_prior = True\nsteps_per_epoch = 5\n"
                               f"new_lr_scale = 10.0\npose_smoothing_vs = 'imu_only'\n"
                               f"init_from = {str(tmp_path / 'runs/one/imu_only/best.pt')!r}\n")
    stage1 = tmp_path / "stage1.py"
    stage1.write_text(common + f"name = 'one'\nmodels = 'imu_only'\nsteps_per_epoch = 10\nthen = {str(stage2)!r}\n")
    runs = train.main(["--config", str(stage1)])
    assert [r.parts[-2:] for r in runs] == [("one", "imu_only"), ("two", "uip"), ("two", "imu_only")]
    out = capsys.readouterr().out
    assert "[uip] warm start from" in out and "1 widened" in out
    ck = torch.load(runs[1] / "ckpt.pt", weights_only=False)
    assert ck["step"] == 5 and ck["config"]["init_from"].endswith("one/imu_only/best.pt")
    assert [g["lr_scale"] for g in ck["optimizer"]["param_groups"]] == [1.0, 10.0]
    for run in runs[1:]:  # then each stage-2 model's output low-pass, chosen on the validation clips
        best = torch.load(run / "best.pt", weights_only=False)
        rule = json.loads((run / "smoothing.json").read_text())
        assert best["model_args"]["pose_smoothing"] == rule["chosen"] == best["pose_smoothing_rule"]["chosen"]
        assert rule["chosen"] in smoothing.GRID and "0.0" in rule["tried"] and rule["validation_frames"] > 0
        assert f"[{run.name}] output low-pass alpha {rule['chosen']}" in out
        assert torch.load(run / "ckpt.pt", weights_only=False)["model_args"]["pose_smoothing"] == 0.0  # resumes as trained
        leaf = rule.get("leaf")  # UIP's leaf correction low-pass, chosen first
        assert (leaf is not None) == (run.name == "uip")
        if leaf:
            assert best["model_args"]["leaf_smoothing"] == leaf["chosen"] in smoothing.LEAF_GRID and "0.0" in leaf["tried"]
            assert f"[uip] leaf correction low-pass {leaf['chosen']}" in out


def test_pose_smoothing_rule_spends_half_the_gain():
    """smoothing.choose: the strongest alpha whose SIP and position errors stay within half
    the model's gain over the reference; no gain, nothing spent; the walk stops at the first
    alpha over the limit."""
    ref = {"sip_err_deg": 10.0, "pos_err_cm": 5.0, "jitter_km_s3": 0.3}
    curve = lambda sip, pos: {"sip_err_deg": sip, "pos_err_cm": pos, "jitter_km_s3": 0.0}
    gain = {0.0: curve(9.0, 4.8), 0.1: curve(9.2, 4.85), 0.2: curve(9.4, 4.88), 0.3: curve(9.45, 4.9), 0.4: curve(9.6, 4.89)}
    assert smoothing.choose(gain, ref) == 0.3  # limits 9.5 deg and 4.9 cm: 0.3 sits on one, 0.4 is over the other
    assert smoothing.choose({**gain, 0.2: curve(9.4, 4.95)}, ref) == 0.1  # over at 0.2: 0.3 is not looked at
    worse = {0.0: curve(10.5, 5.2), 0.1: curve(10.5, 5.2), 0.2: curve(10.6, 5.2)}
    assert smoothing.choose(worse, ref) == 0.1  # no gain: only what costs nothing
    assert smoothing.choose({0.0: ref, 0.1: curve(10.01, 5.0)}, ref) == 0.0


def test_leaf_smoothing_rule_costs_nothing():
    """smoothing.choose_leaf: the strongest factor at which neither SIP nor position error
    exceeds its value without the low-pass; the walk stops at the first that does."""
    curve = lambda sip, pos: {"sip_err_deg": sip, "pos_err_cm": pos, "jitter_km_s3": 0.0}  # noqa: E731
    tried = {0.0: curve(9.0, 4.8), 0.05: curve(8.9, 4.79), 0.1: curve(8.95, 4.8), 0.15: curve(9.01, 4.7), 0.2: curve(8.9, 4.7)}
    assert smoothing.choose_leaf(tried) == 0.1  # 0.15 is over on SIP: 0.2 is not looked at
    assert smoothing.choose_leaf({0.0: curve(9.0, 4.8), 0.05: curve(8.9, 4.81)}) == 0.0
