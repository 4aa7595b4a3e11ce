"""`--distance-filter`: the shards' distances from one EKF over the whole body (the default)
are closer to the truth than those of the 15 pair filters. On real clips: a walk (CMU
02_01, ASF/AMC, cut to four seconds) and a playground clip (CMU 01_12)."""
import dataclasses
import tarfile

import numpy as np
import pytest

from train import dataset
from train.tests.test_dataset_reverse import walk_job


def distance_rmse_m(arrays) -> float:
    measured = arrays["model_input"][:, 72:87] * arrays["distance_normaliser_m"][:, None]
    return float(np.sqrt(np.mean((measured - arrays["distance_true_m"]) ** 2)))


def test_the_body_filter_distances_are_closer_to_the_truth():
    plain = dataset.BuildConfig(mirror_probability=0.0, speed_range=(1.0, 1.0), reverse_fraction=0.0)
    _, pairs = dataset.process_clip(walk_job(dataclasses.replace(plain, distance_filter="pairs")))
    _, body = dataset.process_clip(walk_job(dataclasses.replace(plain, distance_filter="body")))
    assert pairs is not None and body is not None
    assert np.array_equal(pairs["distance_true_m"], body["distance_true_m"]), "the same simulated session"
    assert np.isfinite(body["model_input"][:, 72:87]).all()
    e_pairs, e_body = distance_rmse_m(pairs), distance_rmse_m(body)
    assert e_body < 0.9 * e_pairs, (e_body, e_pairs)


def test_an_unknown_filter_is_refused():
    meta, arrays = dataset.process_clip(walk_job(dataclasses.replace(dataset.BuildConfig(), distance_filter="kalman")))
    assert arrays is None and "distance_filter" in meta["reason"]


def test_the_body_filter_does_not_lose_a_node_on_a_playground_clip():
    """CMU 01_12 (test split, climbing on a playground), as the test shards build it: with a
    gate that refused good ranges and no reacquisition the body filter once locked a wrist
    out and dead-reckoned it 8 m away (4 m RMSE over the clip)."""
    name = "cmu-asfamc.tar.xz/cmu-asfamc/subjects/01/01_12.amc"
    with tarfile.open(dataset.shared_dir() / "data" / "mocap" / "cmu-asfamc.tar.xz", mode="r:xz") as tar:
        asf = tar.extractfile("cmu-asfamc/subjects/01/01.asf").read().decode("latin-1")
        amc = tar.extractfile("cmu-asfamc/subjects/01/01_12.amc").read().decode("latin-1")
    errors = {}
    for filt in ("pairs", "body"):
        cfg = dataclasses.asdict(dataset.BuildConfig(distance_filter=filt))
        meta, arrays = dataset.process_clip((name, "amc", (asf, "01.asf", amc, "01_12.amc"), "test", cfg))
        assert arrays is not None, meta
        e = arrays["model_input"][:, 72:87] * arrays["distance_normaliser_m"][:, None] - arrays["distance_true_m"]
        errors[filt] = e[np.isfinite(e)]
    rmse = {k: float(np.sqrt(np.mean(e ** 2))) for k, e in errors.items()}
    assert rmse["body"] < rmse["pairs"], rmse
    assert np.abs(errors["body"]).max() < 1.0, np.abs(errors["body"]).max()
