"""Simulate a mocap clip, fuse it with the host pipeline, compare with the truth.

    python tests/python/sim_vs_pipeline.py 07_01          # CMU walk (cgspeed BVH)
    python tests/python/sim_vs_pipeline.py 08.bvh --seed 2

The precise version of this comparison, with the simulator's full truth, is the Rust
harness `core-rs/crates/uip-fusion/tests/realistic.rs` (`diagnose`); this script is the
quick look through the `uip_core` binding. Two things it must get right (the first
version of it did not, see ARCHITECTURE.md of uip-fusion, "Realistic acceptance"):

- time: the pipeline's frame at host time t shows node n's sample from t - L_n, with
  L_n the node's minimum link latency (8-26 ms, per node). L_n is found here as the
  lag that best aligns the node's free acceleration with the truth, which is then
  interpolated at t - L_n;
- heading: calibration turns the T-posed body to face +z; the simulator's T-pose faces
  the clip's first heading, so the truth is turned by that heading first.
"""
import argparse
import tarfile

import numpy as np
import uip_core

SEGMENT_JOINTS = [18, 19, 4, 5, 15, 0]  # lw, rw, lk, rk, head, pelvis
NAMES = ["lw", "rw", "lk", "rk", "head", "pelvis"]


def qmul(a, b):
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], -1)


def rotate(q, v):
    qv = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], -1)
    return qmul(qmul(q, qv), q * np.array([1, -1, -1, -1]))[..., 1:]


def slerp_series(t_src, q_src, t):
    """Orientations (N, 4) sampled at t_src, at times t (sign-continuous slerp)."""
    q = q_src.copy()
    for k in range(1, len(q)):
        if (q[k] * q[k - 1]).sum() < 0:
            q[k] = -q[k]
    i = np.clip(np.searchsorted(t_src, t) - 1, 0, len(t_src) - 2)
    w = np.clip((t - t_src[i]) / (t_src[i + 1] - t_src[i]), 0, 1)[:, None]
    a, b = q[i], q[i + 1]
    ang = np.arccos(np.clip((a * b).sum(-1, keepdims=True), -1, 1))
    s = np.sin(ang)
    small = s < 1e-9
    wa = np.where(small, 1 - w, np.sin((1 - w) * ang) / np.where(small, 1, s))
    wb = np.where(small, w, np.sin(w * ang) / np.where(small, 1, s))
    out = wa * a + wb * b
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def interp(t_src, x_src, t):
    return np.stack([np.interp(t, t_src, x_src[:, k]) for k in range(x_src.shape[1])], -1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("clip", help="part of a member name of cmu-bvh.tar.xz, e.g. 07_01 or 08.bvh")
    ap.add_argument("--archive", default="../shared/data/mocap/cmu-bvh.tar.xz")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--noise-free", action="store_true")
    args = ap.parse_args()

    tf = tarfile.open(args.archive, "r:xz")
    member = next(m for m in tf.getmembers() if m.name.endswith(".bvh") and args.clip in m.name)
    mo = uip_core.import_bvh(tf.extractfile(member).read().decode("latin-1"), member.name)
    print(member.name, mo.frames, "frames,", mo.skeleton)

    sim = uip_core.simulate(mo, 1.75, args.seed, noise_free=args.noise_free)
    p = uip_core.Pipeline(body_height_m=1.75)
    calibrated = False
    for ht, b in sim["notifications"]:
        p.push(b, ht)
        p.poll(ht)
        if not calibrated and ht > sim["still_s"]:
            p.calibrate("still", 0.5, sim["still_s"] - 0.2)
            p.calibrate("tpose", 0.5, sim["still_s"] - 0.2)
            calibrated = True
    f = p.take_frames()

    # Truth in the pipeline's world: turn by the T-pose heading (the clip's first yaw).
    fk = uip_core.forward_kinematics(mo, 1.75)
    pelvis0 = fk["joint_rot_world_wxyz"][0, 0]
    fwd = rotate(pelvis0, np.array([0.0, 0.0, 1.0]))
    yaw = np.arctan2(fwd[0], fwd[2])
    align = np.array([np.cos(-yaw / 2), 0.0, np.sin(-yaw / 2), 0.0])
    t_truth = np.asarray(sim["time_s"])
    clip = np.asarray(sim["clip_frame"]) >= 0
    t_clip = t_truth[clip]
    acc_truth = rotate(align, np.asarray(sim["free_acc_world"]))
    seg_truth = qmul(align, fk["joint_rot_world_wxyz"][:, SEGMENT_JOINTS])  # (clip frames, 6, 4)

    t = np.asarray(f["time_s"])
    mask = (t > sim["prefix_s"] + 0.05) & (t < t_clip[-1])
    t = t[mask]
    print(f"{mask.sum()} frames evaluated")
    lags = np.arange(0.0, 0.041, 0.001)
    for n in range(6):
        acc = f["acc_world_mps2"][mask, n]
        errs = [np.sqrt(((acc - interp(t_truth, acc_truth[:, n], t - L)) ** 2).sum(-1).mean()) for L in lags]
        L = lags[int(np.argmin(errs))]
        q_true = slerp_series(t_clip, seg_truth[:, n], t - L)
        q_est = f["ori_world_wxyz"][mask, n]
        ang = np.degrees(2 * np.arccos(np.clip(np.abs((q_true * q_est).sum(-1)), 0, 1)))
        a_true = interp(t_truth, acc_truth[:, n], t - L)
        print(f"{NAMES[n]:6s} latency {L * 1e3:4.0f} ms | orientation {np.sqrt((ang ** 2).mean()):5.2f} deg RMS "
              f"(p95 {np.percentile(ang, 95):5.2f}) | free acc error {min(errs):5.2f} of "
              f"{np.sqrt((a_true ** 2).sum(-1).mean()):5.2f} m/s2 RMS")

    # Distances: truth at the frame time minus a typical latency (20 ms).
    d_true = interp(t_truth, np.asarray(sim["distance_m"]), t - 0.02)
    occl = interp(t_truth, np.asarray(sim["occluded_fraction"]), t - 0.02) >= 0.2
    filt = f["distance_m"][mask] - d_true
    raw = f["raw_distance_m"][mask] - d_true
    ok = np.isfinite(filt) & np.isfinite(raw)
    rmse = lambda e, m: np.sqrt((e[m] ** 2).mean())
    print(f"distances filtered / raw RMSE: all {rmse(filt, ok):.3f} / {rmse(raw, ok):.3f} m, "
          f"occluded {rmse(filt, ok & occl):.3f} / {rmse(raw, ok & occl):.3f} m")


if __name__ == "__main__":
    main()
