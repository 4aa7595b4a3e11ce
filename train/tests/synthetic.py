"""Synthetic shards in the `docs/dataset.md` format: a CODE-PATH FIXTURE, NOT TRAINING DATA.

The motion is random smooth joint rotations on the canonical body with a root walking
about; inputs are computed from it the way `uip_fusion::features` lays them out (no
pipeline, no realistic sensor noise, Gaussian distance noise only). It exists so the
loader, model, training, export and metrics run end to end before real shards exist and
inside the fast test suite. Never train a model meant for use on it.

    python -m train.tests.synthetic OUT_DIR [--clips N] [--frames T] [--seed S]
writes OUT_DIR/shard-0000.npz and OUT_DIR/meta.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from train.body.skeleton import forward_kinematics, load_body, sensor_mounts
from train.layout import (FOOT_JOINTS, FPS, HEAD_PELVIS_PAIR, JOINTS, N_JOINTS, PAIRS, ROOT_SENSOR, SENSOR_JOINTS,
                          SENSORS)
from train.rotations import axis_angle_to_rotmat, rotmat_to_quat_wxyz


def synthetic_clip(frames: int, rng: np.random.Generator, dist_noise_m: float = 0.03) -> dict[str, np.ndarray]:
    """One clip of every per-frame key of the shard format, float32."""
    body = load_body()
    t = np.arange(frames) / FPS
    # Local joint rotations: two sinusoids per axis, up to ~0.5 rad, 0.2-1.5 Hz.
    amp = rng.uniform(0.0, 0.25, (2, N_JOINTS, 3))
    freq = rng.uniform(0.2, 1.5, (2, N_JOINTS, 3))
    phase = rng.uniform(0, 2 * np.pi, (2, N_JOINTS, 3))
    aa = (amp[:, None] * np.sin(2 * np.pi * freq[:, None] * t[None, :, None, None] + phase[:, None])).sum(0)
    heading = rng.uniform(-np.pi, np.pi) + 0.3 * np.sin(2 * np.pi * 0.1 * t)
    rot_local = axis_angle_to_rotmat(aa)  # (T, 24, 3, 3)
    yaw = axis_angle_to_rotmat(np.stack([0 * heading, heading, 0 * heading], -1))
    rot_local[:, 0] = yaw @ axis_angle_to_rotmat(0.2 * aa[:, 0])  # root: heading and a small tilt
    speed = rng.uniform(0.0, 1.5)
    fwd = np.stack([np.sin(heading), 0 * heading, np.cos(heading)], -1)  # body faces +z
    root = np.cumsum(fwd * speed / FPS, 0) + [0.0, body.offsets_m[0, 1], 0.0]
    root[:, 1] += 0.02 * np.sin(2 * np.pi * 1.8 * t)
    rot_g, pos = forward_kinematics(rot_local, body, root)  # (T, 24, 3, 3), (T, 24, 3)

    mounts = sensor_mounts(rot_g, pos, body)  # (T, 6, 3) world
    seg = rot_g[:, list(SENSOR_JOINTS)]  # (T, 6, 3, 3) segment orientations
    acc = np.gradient(np.gradient(mounts, 1 / FPS, axis=0), 1 / FPS, axis=0)  # (T, 6, 3) free acc, world
    dist_true = np.stack([np.linalg.norm(mounts[:, i] - mounts[:, j], axis=-1) for i, j in PAIRS], -1)  # (T, 15)
    dist_meas = dist_true + dist_noise_m * rng.standard_normal(dist_true.shape)

    # Model input exactly as features.rs: root frame, row-major matrices, normalised distances.
    r_root = seg[:, ROOT_SENSOR]  # (T, 3, 3)
    r_inv = np.swapaxes(r_root, -1, -2)
    acc_in = np.einsum("tij,tsj->tsi", r_inv, acc - acc[:, ROOT_SENSOR:ROOT_SENSOR + 1])
    acc_in[:, ROOT_SENSOR] = np.einsum("tij,tj->ti", r_inv, acc[:, ROOT_SENSOR])
    ori_in = np.einsum("tij,tsjk->tsik", r_inv, seg)
    ori_in[:, ROOT_SENSOR] = r_root
    normaliser = float(dist_true[0, HEAD_PELVIS_PAIR])  # one per clip, as the pipeline's (features.rs)
    dist_in = dist_meas / normaliser
    model_input = np.concatenate([acc_in.reshape(frames, -1), ori_in.reshape(frames, -1), dist_in], -1)

    leaf = np.einsum("tij,tsj->tsi", r_inv, mounts[:, :5] - mounts[:, ROOT_SENSOR:ROOT_SENSOR + 1])
    vel = np.diff(root, axis=0, prepend=root[:1] - (root[1:2] - root[:1]))  # m/frame, backward difference
    feet = pos[:, list(FOOT_JOINTS)]
    foot_speed = np.linalg.norm(np.gradient(feet, 1 / FPS, axis=0), axis=-1)  # (T, 2)
    contact = foot_speed < np.median(foot_speed)  # fixture rule: some frames of each class
    f32 = lambda a: np.asarray(a, dtype=np.float32)  # noqa: E731
    return {
        "model_input": f32(model_input),
        "leaf_pos_root": f32(leaf),
        "pose_local_wxyz": f32(rotmat_to_quat_wxyz(rot_local)),
        "joint_pos_world": f32(pos),
        "root_trans": f32(root),
        "root_vel_root": f32(np.einsum("tij,tj->ti", r_inv, vel)),
        "contact": f32(contact),
        "distance_true_m": f32(dist_true),
        "occluded_fraction": np.zeros_like(dist_true, dtype=np.float32),
        "acc_mag": f32(np.linalg.norm(acc, axis=-1)),
        "distance_normaliser_m": np.full(frames, normaliser, np.float32),
    }


def write_synthetic_split(out_dir: Path, clips: int = 2, frames: int = 240, seed: int = 0, split: str = "train") -> Path:
    """Writes one shard of `clips` clips (`frames` each, +-20 %) and its meta.json."""
    rng = np.random.default_rng(seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lengths = [int(frames * rng.uniform(0.8, 1.2)) for _ in range(clips)]
    data = [synthetic_clip(n, rng) for n in lengths]
    arrays = {k: np.concatenate([d[k] for d in data]) for k in data[0]}
    arrays["clip_offsets"] = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    arrays["body_height_m"] = np.full(clips, load_body().height_m, dtype=np.float32)
    np.savez(out_dir / "shard-0000.npz", **arrays)
    meta = {"format": 1, "split": split, "fps": FPS, "sensors": list(SENSORS), "pairs": [list(p) for p in PAIRS],
            "joints": list(JOINTS), "skipped": [], "builder": {"git": None, "seed": seed, "config": {"synthetic": True}},
            "clips": [{"name": f"synthetic/clip{c:03d}", "frames": n, "shard": 0, "mirrored": False, "speed": 1.0,
                       "height_m": load_body().height_m, "seed": seed} for c, n in enumerate(lengths)]}
    (out_dir / "meta.json").write_text(json.dumps(meta, indent=1))
    return out_dir


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--clips", type=int, default=2)
    ap.add_argument("--frames", type=int, default=240)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    write_synthetic_split(a.out_dir, a.clips, a.frames, a.seed)
