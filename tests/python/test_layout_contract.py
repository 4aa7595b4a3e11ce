"""One layout, defined in the Rust core (`uip_fusion::layout`), seen identically from
Python: the frame arrays `uip_core.Pipeline.take_frames` returns, the model-input slices
of `train.layout`, and the shipped model's sidecar."""

import json
from pathlib import Path

import numpy as np
import uip_core

from train import layout as L

ROOT = Path(__file__).resolve().parents[2]


def test_frames_carry_the_core_field_names_and_shapes():
    core = uip_core.layout()
    frames = uip_core.Pipeline().take_frames()  # no data: empty arrays, but every field
    assert list(frames) == [f["name"] for f in core["frame"]["fields"]]
    for f in core["frame"]["fields"]:
        assert frames[f["name"]].shape == (0, *f["shape"]), f["name"]
        assert int(np.prod(f["shape"] or [1])) == f["len"]
    assert "ori_world_wxyz" in frames, "quaternions are w-first, and named so"


def test_train_layout_matches_the_core():
    core = uip_core.layout()
    mi = {f["name"]: (f["offset"], f["len"]) for f in core["model_input"]["fields"]}
    assert mi["acc_root_frame_mps2"] == (L.ACC.start, L.ACC.stop - L.ACC.start)
    assert mi["ori_root_frame_rowmajor3x3"] == (L.ORI.start, L.ORI.stop - L.ORI.start)
    assert mi["dist_over_head_pelvis"] == (L.DIST.start, L.DIST.stop - L.DIST.start)
    assert core["model_input"]["stride"] == L.INPUT_DIM
    assert tuple(core["joints"]) == L.JOINTS
    assert len(core["pairs"]) == L.N_PAIRS


def test_shipped_sidecar_matches_the_core():
    core = uip_core.layout()
    side = json.loads((ROOT / "public/models/uip.json").read_text())
    got = [(f["name"], f["offset"], f["len"]) for f in side["input"]["layout"]]
    assert got == [(f["name"], f["offset"], f["len"]) for f in core["model_input"]["fields"]]
    outputs = {o["name"]: o["shape"] for o in side["outputs"]}
    for f in core["pose"]["fields"]:
        assert f["name"] in outputs, f["name"]
        assert int(np.prod(outputs[f["name"]][2:])) == f["len"], f["name"]
