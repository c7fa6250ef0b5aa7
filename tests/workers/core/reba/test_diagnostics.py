"""Mapping diagnostics on hand-made alignments: the identity, a constant map, parallel codes."""

import numpy as np
import pytest

from workers.core.reba.diagnostics import (
    COLLAPSE_THRESHOLDS,
    MappingDiagnostics,
    mapping_diagnostics,
    mean_pairwise_cosine,
)


class IdentityAlignment:
    """Codes are the points themselves; decoding and mapping return them."""

    def encode_y(self, y: np.ndarray) -> np.ndarray:
        return y - 0.5  # centred, so distinct points have distinct directions

    def decode_y(self, z: np.ndarray) -> np.ndarray:
        return z + 0.5

    def y_to_x(self, y: np.ndarray) -> np.ndarray:
        return y


class ConstantAlignment:
    """Every point to one code, one reconstruction and one source point."""

    def encode_y(self, y: np.ndarray) -> np.ndarray:
        return np.ones((len(y), 4))

    def decode_y(self, z: np.ndarray) -> np.ndarray:
        return np.full((len(z), 3), 0.5)

    def y_to_x(self, y: np.ndarray) -> np.ndarray:
        return np.full((len(y), 5), 0.3)


@pytest.fixture
def target() -> np.ndarray:
    return np.random.default_rng(0).random((400, 3)).astype(np.float32)


def test_the_identity_keeps_everything(target: np.ndarray) -> None:
    d = mapping_diagnostics(IdentityAlignment(), target)
    assert d.reconstruction_ratio == pytest.approx(0.0, abs=1e-9)
    assert d.mapped_spread == pytest.approx(1.0)
    assert abs(d.code_cosine) < 0.1  # uniform points around their centre: no common direction
    assert not d.collapsed
    assert d.to_dict() == {
        "reconstruction_ratio": d.reconstruction_ratio,
        "mapped_spread": d.mapped_spread,
        "code_cosine": d.code_cosine,
        "collapsed": False,
    }


def test_a_constant_map_is_collapsed_on_every_count(target: np.ndarray) -> None:
    d = mapping_diagnostics(ConstantAlignment(), target)
    assert d.mapped_spread == pytest.approx(0.0, abs=1e-9)
    assert d.code_cosine == pytest.approx(1.0)
    assert d.reconstruction_ratio == pytest.approx(
        float(np.square(target - 0.5).mean() / target.var(axis=0).mean()), rel=1e-5
    )
    assert d.collapsed


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("reconstruction_ratio", COLLAPSE_THRESHOLDS["reconstruction_ratio"] + 0.01),
        ("mapped_spread", COLLAPSE_THRESHOLDS["mapped_spread"] - 0.01),
        ("code_cosine", COLLAPSE_THRESHOLDS["code_cosine"] + 0.01),
    ],
)
def test_any_one_measurement_past_its_threshold_means_collapsed(field: str, value: float) -> None:
    healthy = {"reconstruction_ratio": 0.2, "mapped_spread": 1.0, "code_cosine": 0.5}
    assert not MappingDiagnostics(**healthy).collapsed
    assert MappingDiagnostics(**{**healthy, field: value}).collapsed


def test_mean_pairwise_cosine_matches_the_full_matrix() -> None:
    codes = np.random.default_rng(1).normal(size=(50, 6)) + 0.3
    unit = codes / np.linalg.norm(codes, axis=1, keepdims=True)
    matrix = unit @ unit.T
    expected = (matrix.sum() - np.trace(matrix)) / (50 * 49)
    assert mean_pairwise_cosine(codes) == pytest.approx(expected)
    assert mean_pairwise_cosine(np.tile(codes[:1], (10, 1))) == pytest.approx(1.0)
