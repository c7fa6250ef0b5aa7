"""Each ReBA loss term against its equation, re-implemented with plain loops on tiny tensors."""

import math

import numpy as np
import pytest
import torch

from workers.core.reba.losses import (
    alignment_loss,
    geometry_loss,
    latent_norm,
    reconstruction_loss,
    reward_weight,
)
from workers.core.reba.neighbours import cos_d

B, M, K = 4, 3, 2  # pairs, latent size, neighbours


def _cos(a: list[float], b: list[float]) -> float:
    dot = sum(u * v for u, v in zip(a, b, strict=True))
    return dot / (math.sqrt(sum(u * u for u in a)) * math.sqrt(sum(v * v for v in b)))


def ref_weight(rx: list[float], ry: list[float], delta: float) -> list[float]:
    return [math.exp(-abs(a - b) / delta**2) for a, b in zip(rx, ry, strict=True)]


def ref_alignment(zx: list[list[float]], zy: list[list[float]], w: list[float]) -> float:
    return sum(-_cos(a, b) * wi for a, b, wi in zip(zx, zy, w, strict=True)) / len(w)


def ref_geometry(z: list[list[float]], zn: list[list[list[float]]], target: list[list[float]]):
    terms = [
        (target[i][j] - _cos(z[i], zn[i][j])) ** 2 for i in range(len(z)) for j in range(len(zn[i]))
    ]
    return sum(terms) / len(terms)


def ref_mse(a: list[list[float]], b: list[list[float]]) -> float:
    terms = [(u - v) ** 2 for ra, rb in zip(a, b, strict=True) for u, v in zip(ra, rb, strict=True)]
    return sum(terms) / len(terms)


def ref_norm(z: list[list[float]]) -> float:
    return sum(math.sqrt(sum(v * v for v in row)) for row in z) / len(z)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def test_reward_weight_is_eq_5_3(rng: np.random.Generator) -> None:
    rx, ry = rng.random(B), rng.random(B)
    rx[0] = ry[0]  # identical rewards: weight exactly 1
    for delta in (0.25, 0.7):
        got = reward_weight(torch.tensor(rx), torch.tensor(ry), delta)
        np.testing.assert_allclose(got.numpy(), ref_weight(list(rx), list(ry), delta), rtol=1e-12)
        assert got[0] == 1.0
    # Table A.2's δ = 0.25: a gap of 0.0625 = δ² gives e^-1.
    pair = torch.tensor([0.5, 0.5625], dtype=torch.float64)
    one = reward_weight(pair[:1], pair[1:], 0.25)
    assert one.item() == pytest.approx(math.exp(-1.0), rel=1e-12)


def test_alignment_loss_is_eq_5_10(rng: np.random.Generator) -> None:
    zx, zy, w = rng.normal(size=(B, M)), rng.normal(size=(B, M)), rng.random(B)
    got = alignment_loss(torch.tensor(zx), torch.tensor(zy), torch.tensor(w))
    assert got.item() == pytest.approx(ref_alignment(zx.tolist(), zy.tolist(), list(w)), rel=1e-12)
    # Parallel codes with weight 1 reach the minimum -1, opposite codes the maximum +1.
    z = torch.tensor(zx)
    assert alignment_loss(z, 2.0 * z, torch.ones(B)).item() == pytest.approx(-1.0, abs=1e-12)
    assert alignment_loss(z, -z, torch.ones(B)).item() == pytest.approx(1.0, abs=1e-12)


def test_geometry_loss_is_eq_5_11(rng: np.random.Generator) -> None:
    z, zn = rng.normal(size=(B, M)), rng.normal(size=(B, K, M))
    target = rng.uniform(-1, 1, size=(B, K))
    got = geometry_loss(torch.tensor(z), torch.tensor(zn), torch.tensor(target))
    want = ref_geometry(z.tolist(), zn.tolist(), target.tolist())
    assert got.item() == pytest.approx(want, rel=1e-12)
    # Neighbours at the target cosine cost nothing: cos(z, 3z) = 1.
    zt = torch.tensor(z)
    same = geometry_loss(zt, 3.0 * zt.unsqueeze(1).expand(B, K, M), torch.ones(B, K))
    assert same.item() == pytest.approx(0.0, abs=1e-12)


def test_reconstruction_loss_is_the_mean_squared_error(rng: np.random.Generator) -> None:
    a, b = rng.normal(size=(B, M)), rng.normal(size=(B, M))
    got = reconstruction_loss(torch.tensor(a), torch.tensor(b))
    assert got.item() == pytest.approx(ref_mse(a.tolist(), b.tolist()), rel=1e-12)
    assert reconstruction_loss(torch.tensor(a), torch.tensor(a)).item() == 0.0


def test_latent_norm_is_the_mean_euclidean_norm(rng: np.random.Generator) -> None:
    z = rng.normal(size=(B, M))
    assert latent_norm(torch.tensor(z)).item() == pytest.approx(ref_norm(z.tolist()), rel=1e-12)
    assert latent_norm(torch.tensor([[3.0, 4.0, 0.0], [0.0, 0.0, 1.0]])).item() == 3.0


def test_cos_d_is_eq_5_5_to_5_6() -> None:
    distances = np.array([[0.0, 0.5], [1.0, 2.0]])
    for n in (1, 3, 17):
        got = cos_d(distances, n)
        assert got.dtype == np.float32
        want = [[1.0 - 2.0 * d / math.sqrt(n) for d in row] for row in distances.tolist()]
        np.testing.assert_allclose(got, want, rtol=1e-6)
    # Opposite corners of the unit cube (distance √N) map to cosine -1, a point to itself to 1.
    assert cos_d(np.array([math.sqrt(5.0), 0.0]), 5).tolist() == pytest.approx([-1.0, 1.0])
