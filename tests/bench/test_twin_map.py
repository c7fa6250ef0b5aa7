"""A twin's map is measured against the identity with references that order as they should."""

from __future__ import annotations

import numpy as np
import pytest

from bench.twin_map import identity_agreement, references


def _points() -> np.ndarray:
    rng = np.random.default_rng(3)
    points = rng.normal(size=(4000, 3)) * [1.0, 5.0, 0.1]
    return np.column_stack([points, np.full(4000, 2.0)])  # a constant dimension is skipped


def test_the_identity_and_its_rescalings_agree_and_a_collapsed_map_does_not() -> None:
    points = _points()
    same = identity_agreement(points, points)
    assert same == {"relative_sq_error": 0.0, "mean_dim_correlation": pytest.approx(1.0)}
    rescaled = identity_agreement(points * [2.0, -1.0, 3.0, 1.0] + 1.0, points)
    assert rescaled["mean_dim_correlation"] == pytest.approx(1 / 3)  # dimension 1 flipped sign
    assert rescaled["relative_sq_error"] > 1.0
    collapsed = identity_agreement(np.broadcast_to(points.mean(axis=0), points.shape), points)
    assert collapsed == {"relative_sq_error": pytest.approx(1.0), "mean_dim_correlation": 0.0}


def test_the_references_order_identity_collapse_shuffled() -> None:
    found = references(_points())
    errors = [found[name]["relative_sq_error"] for name in ("identity", "collapse", "shuffled")]
    assert errors[0] == 0.0 and errors[1] == pytest.approx(1.0)
    assert errors[2] == pytest.approx(2.0, abs=0.1)  # an unrelated draw: twice the variance
    assert abs(found["shuffled"]["mean_dim_correlation"]) < 0.05
    noisy = _points() + np.random.default_rng(4).normal(size=(4000, 4)) * 0.05
    partial = identity_agreement(noisy, _points())
    assert 0.0 < partial["relative_sq_error"] < errors[1]
