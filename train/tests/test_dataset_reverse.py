"""`--reverse-fraction`: a train clip played backwards walks backwards in its targets, the
choice is by name and leaves every other clip's augmentation as it was. On a real walk,
CMU 02_01 (ASF/AMC), cut to four seconds."""
import dataclasses
import tarfile

import numpy as np

from train import dataset
from train.tests.test_dataset_folder import amc_cut


def walk_job(cfg: dataset.BuildConfig):
    with tarfile.open(dataset.shared_dir() / "data" / "mocap" / "cmu-asfamc.tar.xz", mode="r:xz") as tar:
        asf = tar.extractfile("cmu-asfamc/subjects/02/02.asf").read().decode()
        amc = tar.extractfile("cmu-asfamc/subjects/02/02_01.amc").read().decode()
    return ("cmu/02_01", "asf", (asf, "02.asf", amc_cut(amc, 480), "02_01.amc"), "train", dataclasses.asdict(cfg))


def test_a_reversed_walk_walks_backwards_and_the_choice_is_by_name():
    plain = dataset.BuildConfig(mirror_probability=0.0, speed_range=(1.0, 1.0), reverse_fraction=0.0)
    fwd_meta, fwd = dataset.process_clip(walk_job(plain))
    rev_meta, rev = dataset.process_clip(walk_job(dataclasses.replace(plain, reverse_fraction=1.0)))
    assert fwd is not None and rev is not None, (fwd_meta, rev_meta)
    assert not fwd_meta["reversed"] and rev_meta["reversed"]
    assert fwd_meta["height_m"] == rev_meta["height_m"], "the clip's random draws do not change"
    # The model faces +z in its root frame: a forward walk moves the root that way.
    forward_mps = lambda a: 60.0 * float(np.mean(a["root_vel_root"][:, 2]))  # noqa: E731
    assert forward_mps(fwd) > 0.5, forward_mps(fwd)
    assert forward_mps(rev) < -0.5, forward_mps(rev)
    assert abs(forward_mps(fwd) + forward_mps(rev)) < 0.2 * forward_mps(fwd)
    # The same poses in the opposite order: frame for frame, once the two are lined up (each
    # build cuts its own calibration prefix, a frame or two apart).
    n = min(len(fwd["pose_local_wxyz"]), len(rev["pose_local_wxyz"])) - 10
    backwards = rev["pose_local_wxyz"][::-1]
    match = [np.abs(np.sum(fwd["pose_local_wxyz"][5:n] * backwards[5 + s:n + s], -1)).mean() for s in range(-5, 6)]
    assert max(match) > 0.9999, match

    half = dataset.BuildConfig(reverse_fraction=0.5)
    names = [f"clip_{i}" for i in range(400)]
    picked = [dataset.is_reversed(half, n) for n in names]
    assert 150 < sum(picked) < 250, sum(picked)
    assert picked == [dataset.is_reversed(half, n) for n in names], "deterministic"
    assert not any(dataset.is_reversed(dataclasses.replace(half, reverse_fraction=0.0), n) for n in names)
    assert all(dataset.is_reversed(dataclasses.replace(half, reverse_fraction=1.0), n) for n in names)
