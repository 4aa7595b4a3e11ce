"""Metrics on hand-made cases with known answers, and the robustness perturbations."""

import numpy as np
import pytest

from train.body.skeleton import forward_kinematics, load_body
from train.evaluate import distance_noise, dropped_rounds, evaluate, heading_drift
from train.layout import DIST, FPS, JOINTS, ORI, PAIRS_OF_SENSOR
from train.metrics import jitter, per_frame_pose_errors, translation_errors
from train.rotations import axis_angle_to_rotmat, quat_wxyz_to_rotmat
from train.shards import Clip, HeadingAugment, drop_node_distances, yaw_rotmat

BODY = load_body()


def identity_pose(frames=4):
    return np.tile(np.eye(3), (frames, 24, 1, 1))


def test_one_hip_turned_90_degrees():
    gt = identity_pose()
    pred = gt.copy()
    l_hip = JOINTS.index("l_hip")
    pred[:, l_hip] = axis_angle_to_rotmat(np.array([0.0, 0.0, np.pi / 2]))
    e = per_frame_pose_errors(pred, gt, BODY)
    # The hip and its chain (knee, ankle, foot) are 90 deg off globally; 4 of 24 joints.
    assert np.allclose(e["angle_err_deg"], 4 * 90 / 24)
    assert np.allclose(e["sip_err_deg"], 90 / 4)  # l_hip is one of the four SIP joints
    # A 90 deg turn about z moves a point v (relative to the hip) by sqrt(2) |v_xy|.
    o = BODY.offsets_m
    chain = [o[4], o[4] + o[7], o[4] + o[7] + o[10]]  # knee, ankle, foot relative to the hip
    expect_cm = 100 * sum(np.sqrt(2) * np.hypot(v[0], v[1]) for v in chain) / 24
    assert np.allclose(e["pos_err_cm"], expect_cm)


def test_root_and_unobserved_joints_do_not_count():
    gt = identity_pose()
    pred = gt.copy()
    for j in ("pelvis", "l_wrist", "r_ankle", "l_hand", "r_foot"):
        pred[:, JOINTS.index(j)] = axis_angle_to_rotmat(np.array([0.3, -1.0, 0.5]))
    e = per_frame_pose_errors(pred, gt, BODY)
    assert all(np.allclose(e[k], 0.0) for k in ("sip_err_deg", "angle_err_deg", "pos_err_cm"))


def test_jitter_of_a_pure_jerk_signal():
    t = np.arange(20) / FPS
    jerk = 600.0  # m/s^3
    pos = np.zeros((20, 3, 3))
    pos[:, :, 0] = (jerk / 6 * t ** 3)[:, None]  # p = j t^3 / 6: third difference is j dt^3 exactly
    assert np.allclose(jitter(pos), jerk / 1000.0)  # km/s^3
    pos[:, :, 1] = 1.5 * t[:, None]  # constant velocity adds nothing
    assert np.allclose(jitter(pos), 0.6)


def test_translation_error_of_a_scaled_walk():
    t = np.arange(600)
    gt = np.stack([t / FPS, 0 * t, 0 * t], -1).astype(float)  # 1 m/s straight ahead for 10 s
    e2 = translation_errors(gt * 1.1, gt, 2.0)
    assert len(e2) == 600 - 120 and np.allclose(e2, 0.2)  # 10 % over 2 m
    assert np.allclose(translation_errors(gt + [3.0, 1.0, -2.0], gt, 5.0), 0.0)  # a constant offset is no drift
    assert len(translation_errors(gt, gt, 20.0)) == 0  # never travels 20 m


def synthetic_clip_record(clip):
    return Clip("synthetic/a", dict(clip))


def test_perfect_prediction_scores_zero(clip):
    c = synthetic_clip_record(clip)
    gt_rot = quat_wxyz_to_rotmat(c.data["pose_local_wxyz"].astype(np.float64))
    res = evaluate(lambda x: (gt_rot, c.data["root_trans"].astype(np.float64)), [c], body=BODY)
    for k in ("sip_err_deg", "angle_err_deg", "pos_err_cm", "trans_err_2m_m"):
        assert res[k] is None or abs(res[k]) < 1e-3, (k, res[k])
    assert res["jitter_km_s3"] == pytest.approx(res["jitter_gt_km_s3"])
    assert res["frames"] == len(gt_rot) and res["clips"] == 1
    fast = clip["acc_mag"].mean() > 1.0
    assert res["acc_gt_1" if fast else "acc_le_1"]["clips"] == 1


def test_distance_perturbations(clip):
    c = synthetic_clip_record(clip)
    x = c.data["model_input"]
    assert np.allclose(distance_noise(c, 1.0), x, atol=1e-6)
    true = c.data["distance_true_m"] / c.data["distance_normaliser_m"][:, None]
    assert np.allclose(distance_noise(c, 0.0)[:, DIST], true, atol=1e-6)
    assert np.allclose(distance_noise(c, 3.0)[:, DIST] - true, 3 * (x[:, DIST] - true), atol=1e-5)
    missing = drop_node_distances(x, 2)
    assert np.isnan(missing).sum() == 5 * len(x)
    assert np.isnan(missing[:, [DIST.start + k for k in PAIRS_OF_SENSOR[2]]]).all()
    held = dropped_rounds(c, 0.5, np.random.default_rng(0))
    assert np.array_equal(held[:, :DIST.start], x[:, :DIST.start])  # IMU features untouched
    changed = np.flatnonzero((held[:, DIST] != x[:, DIST]).any(1))
    assert len(changed) > 0 and all(np.array_equal(held[t, DIST], held[t - 1, DIST]) for t in changed)


def test_fk_places_the_rest_pose_at_the_offsets():
    _, pos = forward_kinematics(identity_pose(1), BODY)
    assert np.allclose(pos[0, JOINTS.index("l_knee")], BODY.offsets_m[1] + BODY.offsets_m[4])


def test_heading_drift(clip):
    x = synthetic_clip_record(clip).data["model_input"]
    t = np.arange(len(x)) / FPS
    ori = lambda y: y[:, ORI].reshape(-1, 6, 3, 3)
    assert np.abs(ori(x) @ np.swapaxes(ori(x), -1, -2) - np.eye(3)).max() < 1e-5  # the clip's rotations are proper
    assert np.allclose(heading_drift(x, np.zeros(6)), x, atol=1e-5)
    # The whole body drifting alike: the root-frame leaf features stay, the root's heading turns.
    same = heading_drift(x, np.full(6, 5.0))
    assert np.allclose(same[:, :ORI.start + 45], x[:, :ORI.start + 45], atol=1e-4)  # accelerations and leaf orientations
    assert np.allclose(ori(same)[:, 5], yaw_rotmat(5.0 * t) @ ori(x)[:, 5], atol=1e-5)
    # One node (left wrist) drifting: its orientation relative to the root turns by rate * t, the others stay.
    one = heading_drift(x, np.array([6.0, 0, 0, 0, 0, 0]))
    rel = np.swapaxes(ori(x)[:, 0], -1, -2) @ ori(one)[:, 0]
    angle = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    assert np.allclose(angle, 6.0 * t, atol=1e-2)
    assert np.allclose(ori(one)[:, 1:], ori(x)[:, 1:], atol=1e-5)
    assert np.array_equal(one[:, DIST], x[:, DIST], equal_nan=True)  # UWB does not drift


def test_heading_augment(clip):
    """Training's heading errors: off by default (and then drawing no random numbers, so an
    unaugmented run samples as before); when on, orientations and accelerations change,
    distances never, and each node gets an offset within its bound that drifts within its rate."""
    x = synthetic_clip_record(clip).data["model_input"]
    rng = np.random.default_rng(0)
    assert HeadingAugment()(x, rng) is x and rng.random() == np.random.default_rng(0).random()
    aug = HeadingAugment(prob=1.0, offset_deg=10.0, rate_deg_s=2.0)
    y = aug(x, np.random.default_rng(1))
    assert y.dtype == np.float32 and not np.allclose(y[:, ORI], x[:, ORI], atol=1e-3)
    assert np.array_equal(y[:, DIST], x[:, DIST], equal_nan=True)
    # The left wrist's orientation relative to the root turns by |o_0 - o_5 + (r_0 - r_5) t| at most 20 + 4 t deg.
    ori = lambda z: z[:, ORI].reshape(-1, 6, 3, 3)
    t = np.arange(len(x)) / FPS
    rel = np.swapaxes(ori(x)[:, 0], -1, -2) @ ori(y)[:, 0]
    angle = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    assert angle.max() > 0.1 and np.all(angle <= 20.0 + 4.0 * t + 1e-2)
