"""Translation is scored in one frame: the capture world the app draws in.

A real CMU walk, turned about the vertical by several headings before the simulation
(so the T-pose calibration faces a different way each time), goes through the builder
exactly as a training clip does. A *perfect* translation model, one that outputs the true
root velocity in the root frame and integrates it with the pipeline's own pelvis
orientation, as `model.TranslationIntegrator` does, must then score near 0 against the
shard's `root_trans` whatever the heading; against the motion's own world it would not."""

import dataclasses
import tarfile

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from train import dataset
from train.layout import ORI, ROOT_SENSOR
from train.metrics import translation_errors
from train.shards import yaw_rotmat


@pytest.fixture(scope="module")
def walk():
    import uip_core

    with tarfile.open(dataset.shared_dir() / "data" / "mocap" / "cmu-bvh.tar.xz", mode="r:xz") as tar:
        text = tar.extractfile("cmu-bvh/subjects/08/08_02.bvh").read().decode("latin-1")
    return uip_core.import_bvh(text, "08_02.bvh")


def turned_clip(walk, tmp_path, heading_deg: float):
    """The walk turned by `heading_deg` about the vertical, as an AMASS-style file (z up), built as a test clip."""
    q = walk.local_rotations_wxyz
    rot = Rotation.from_quat(q.reshape(-1, 4)[:, [1, 2, 3, 0]])
    to_z_up = Rotation.from_euler("z", heading_deg, degrees=True) * Rotation.from_euler("x", 90, degrees=True)
    aa = rot.as_rotvec().reshape(len(q), 24, 3)
    aa[:, 0] = (to_z_up * Rotation.from_quat(q[:, 0, [1, 2, 3, 0]])).as_rotvec()
    path = tmp_path / f"walk_{heading_deg:g}.npz"
    np.savez(path, poses=aa.reshape(len(q), 72), trans=to_z_up.apply(walk.root_translation_m), mocap_framerate=60.0)
    cfg = dataclasses.asdict(dataset.BuildConfig())
    meta, arrays = dataset.process_clip((path.name, "npz_file", str(path), "test", cfg))
    assert arrays is not None, meta
    return meta, arrays


def perfect_trajectory(arrays) -> np.ndarray:
    """The true root-frame velocity integrated with the pipeline's pelvis orientation."""
    r_pipe = arrays["model_input"][:, ORI].reshape(-1, 6, 3, 3)[:, ROOT_SENSOR].astype(np.float64)  # row-major
    delta = np.einsum("tij,tj->ti", r_pipe, arrays["root_vel_root"].astype(np.float64))
    return arrays["root_trans"][0] + np.cumsum(delta, 0) - delta[0]


@pytest.mark.parametrize("heading_deg", [0.0, 100.0, -150.0])
def test_a_perfect_trajectory_scores_zero_whatever_the_heading(walk, tmp_path, heading_deg):
    meta, arrays = turned_clip(walk, tmp_path, heading_deg)
    gt = arrays["root_trans"].astype(np.float64)
    assert np.linalg.norm(gt[-1] - gt[0]) > 3.0, "the clip must walk far enough for 2 m windows"
    pred = perfect_trajectory(arrays)
    flat = np.array([1.0, 0.0, 1.0])  # the frame question is about the vertical axis: score the horizontal path
    err = translation_errors(pred * flat, gt * flat, 2.0)
    assert len(err) > 20 and err.mean() < 0.02, f"heading {heading_deg}: {err.mean():.3f} m"
    # In 3-D the pipeline's pelvis tilt error (about 2 deg) adds a few cm of vertical drift, no more.
    assert translation_errors(pred, gt, 2.0).mean() < 0.1
    # The motion's own world is the capture world turned back by the T-pose heading:
    # scoring against it (the old convention) fails as soon as the heading is not ~0.
    motion_world = gt @ yaw_rotmat(np.degrees(meta["tpose_heading_rad"])).T
    wrong = translation_errors(pred * flat, motion_world * flat, 2.0).mean()
    turn = abs(np.degrees(meta["tpose_heading_rad"]))
    if turn > 30:
        assert wrong > 0.8, f"heading {heading_deg}: scoring in the motion's world gave only {wrong:.3f} m"


def test_translation_sources_isolate_the_estimate(walk, tmp_path):
    """`evaluate.translation_sources_row` puts truth into the model's own integrator: with the
    true root velocity it scores near 0 whatever the network (here an untrained one, whose
    own path is far off), so the row's other figures measure the estimate, not the frame."""
    from dataclasses import asdict

    from train.evaluate import translation_sources_row
    from train.model import ModelConfig, UIPModel
    from train.shards import Clip

    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    _, arrays = turned_clip(walk, tmp_path, 100.0)
    cfg = ModelConfig(kind="imu_only", hidden=16, layers=1)
    ck = {"model_args": asdict(cfg), "model": UIPModel(cfg).state_dict()}
    row = translation_sources_row(ck, [Clip("walk", arrays)])
    assert set(row) == {"predicted", "true_contacts", "true_root_velocity", "true_height"}
    assert row["true_root_velocity"]["trans_err_2m_m"] < 0.1, row
    assert row["predicted"]["trans_err_2m_m"] > 1.0, row
    # The walk's stance feet are the true ones, but the untrained pose moves them wrongly.
    assert row["true_contacts"]["trans_err_2m_m"] != row["predicted"]["trans_err_2m_m"]
