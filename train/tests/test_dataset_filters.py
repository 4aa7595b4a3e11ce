"""`--distance-filter body`: the shards' distances come from one EKF over the whole body
instead of the 15 pair filters, and are closer to the truth. On a real walk, CMU 02_01
(ASF/AMC), cut to four seconds."""
import dataclasses

import numpy as np
import pytest

from train import dataset
from train.tests.test_dataset_reverse import walk_job


def distance_rmse_m(arrays) -> float:
    measured = arrays["model_input"][:, 72:87] * arrays["distance_normaliser_m"][:, None]
    return float(np.sqrt(np.mean((measured - arrays["distance_true_m"]) ** 2)))


def test_the_body_filter_distances_are_closer_to_the_truth():
    plain = dataset.BuildConfig(mirror_probability=0.0, speed_range=(1.0, 1.0))
    _, pairs = dataset.process_clip(walk_job(plain))
    _, body = dataset.process_clip(walk_job(dataclasses.replace(plain, distance_filter="body")))
    assert pairs is not None and body is not None
    assert np.array_equal(pairs["distance_true_m"], body["distance_true_m"]), "the same simulated session"
    assert np.isfinite(body["model_input"][:, 72:87]).all()
    e_pairs, e_body = distance_rmse_m(pairs), distance_rmse_m(body)
    assert e_body < 0.9 * e_pairs, (e_body, e_pairs)


def test_an_unknown_filter_is_refused():
    meta, arrays = dataset.process_clip(walk_job(dataclasses.replace(dataset.BuildConfig(), distance_filter="kalman")))
    assert arrays is None and "distance_filter" in meta["reason"]
