"""``reba_batch_loss`` (Eq. 5.14 on one batch) against the terms recomputed by hand."""

import dataclasses
import itertools

import pytest
import torch
from torch import Tensor

from workers.core.reba.alignment import (
    LOSS_TERMS,
    NeighbourBatch,
    PointSample,
    SpaceAlignment,
    reba_batch_loss,
)
from workers.core.reba.config import VARIANTS, ReBAConfig

B, K, G, X_DIM, Y_DIM = 4, 2, 5, 3, 2
CUSTOM_LAMBDAS = (1.5, 2.0, 3.0, 0.5, 0.25)


def _cos(a: Tensor, b: Tensor) -> Tensor:
    return (a * b).sum(-1) / (a.norm(dim=-1) * b.norm(dim=-1))


def _mse(a: Tensor, b: Tensor) -> Tensor:
    return ((a - b) ** 2).sum() / a.numel()


class Batch:
    def __init__(self) -> None:
        gen = torch.Generator().manual_seed(3)
        self.x, self.y = torch.rand(B, X_DIM, generator=gen), torch.rand(B, Y_DIM, generator=gen)
        self.rx, self.ry = torch.rand(B, generator=gen), torch.rand(B, generator=gen)
        self.xn = torch.rand(B, K, X_DIM, generator=gen)
        self.yn = torch.rand(B, K, Y_DIM, generator=gen)
        self.cx = torch.rand(B, K, generator=gen) * 2 - 1
        self.cy = torch.rand(B, K, generator=gen) * 2 - 1
        self.gx, self.gy = torch.rand(G, X_DIM, generator=gen), torch.rand(G, Y_DIM, generator=gen)

    def loss(self, alignment: SpaceAlignment, geometry: bool = True) -> Tensor:
        inputs: NeighbourBatch | PointSample | None = None
        if geometry and alignment.config.geometry == "neighbours":
            inputs = NeighbourBatch(self.xn, self.yn, self.cx, self.cy)
        elif geometry:
            inputs = PointSample(self.gx, self.gy)
        return reba_batch_loss(alignment, self.x, self.y, self.rx, self.ry, inputs)

    @staticmethod
    def all_pairs(points: Tensor, z: Tensor) -> Tensor:
        """Eq. 5.4 over every ordered pair, one pair at a time."""
        terms = [
            (1 - 2 * (points[i] - points[j]).norm() / points.shape[1] ** 0.5 - _cos(z[i], z[j]))
            ** 2
            for i in range(len(points))
            for j in range(len(points))
            if i != j
        ]
        return torch.stack(terms).mean()

    def by_hand(self, alignment: SpaceAlignment) -> dict[str, float]:
        """Every term with the networks called one by one (alignment and geometry included)."""
        cfg = alignment.config

        def net(name: str, t: Tensor) -> Tensor:
            if name.endswith("_inv") and cfg.unit_codes:
                t = t / t.norm(dim=-1, keepdim=True)
            return alignment.nets.forward(name, t)

        with torch.no_grad():
            zx, zy = net("f", self.x), net("g", self.y)
            weight = torch.exp(-(self.rx - self.ry).abs() / cfg.delta**2)
            if cfg.geometry == "neighbours":
                zxn = net("f", self.xn.reshape(-1, X_DIM)).reshape(B, K, -1)
                zyn = net("g", self.yn.reshape(-1, Y_DIM)).reshape(B, K, -1)
                geometry = ((self.cx - _cos(zx[:, None], zxn)) ** 2).mean() + (
                    (self.cy - _cos(zy[:, None], zyn)) ** 2
                ).mean()
            else:
                geometry = self.all_pairs(self.gx, net("f", self.gx)) + self.all_pairs(
                    self.gy, net("g", self.gy)
                )
            cycle_x = net("f_inv", net("g", net("g_inv", net("f", self.x))))
            cycle_y = net("g_inv", net("f", net("f_inv", net("g", self.y))))
            terms = {
                "alignment": (-_cos(zx, zy) * weight).mean(),
                "geometry": geometry,
                "reconstruction": _mse(self.x, net("f_inv", zx)) + _mse(self.y, net("g_inv", zy)),
                "cycle": _mse(self.x, cycle_x) + _mse(self.y, cycle_y),
                "latent_norm": zx.norm(dim=-1).mean() + zy.norm(dim=-1).mean(),
            }
        return {k: float(v) for k, v in terms.items()}


def _alignment(variant: str = "seed-literal", **changes: object) -> SpaceAlignment:
    config = dataclasses.replace(ReBAConfig.variant(variant, hidden_sizes=(8,)), **changes)
    return SpaceAlignment(X_DIM, Y_DIM, config, seed=5)


def _weighted(terms: dict[str, float], lambdas: tuple[float, ...]) -> float:
    return sum(lam * terms[name] for lam, name in zip(lambdas, LOSS_TERMS[:5], strict=True))


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("lambdas", [ReBAConfig().lambdas, CUSTOM_LAMBDAS])
def test_every_term_and_the_weighted_total(lambdas: tuple[float, ...], variant: str) -> None:
    alignment, batch = _alignment(variant, lambdas=lambdas), Batch()
    got = batch.loss(alignment)
    assert got.shape == (6,)
    want = batch.by_hand(alignment)
    for i, name in enumerate(LOSS_TERMS[:5]):
        assert got[i].item() == pytest.approx(want[name], rel=1e-5, abs=1e-6), name
    assert got[5].item() == pytest.approx(_weighted(want, lambdas), rel=1e-5)
    assert all(v != 0.0 for v in want.values())  # no term is trivially zero here


def test_without_alignment_term_the_total_excludes_it() -> None:
    alignment, batch = _alignment(alignment_loss=False, lambdas=CUSTOM_LAMBDAS), Batch()
    got = batch.loss(alignment)
    want = batch.by_hand(alignment)
    assert got[0].item() == 0.0
    want["alignment"] = 0.0
    for i, name in enumerate(LOSS_TERMS[1:5], start=1):
        assert got[i].item() == pytest.approx(want[name], rel=1e-5), name
    assert got[5].item() == pytest.approx(_weighted(want, CUSTOM_LAMBDAS), rel=1e-5)


@pytest.mark.parametrize("given_neighbours", [False, True])
def test_without_geometry_term_it_is_zero(given_neighbours: bool) -> None:
    alignment, batch = _alignment(geometry_loss=False, lambdas=CUSTOM_LAMBDAS), Batch()
    got = batch.loss(alignment, geometry=given_neighbours)
    want = batch.by_hand(alignment)
    assert got[1].item() == 0.0
    want["geometry"] = 0.0
    for i, name in enumerate(LOSS_TERMS[:5]):
        assert got[i].item() == pytest.approx(want[name], rel=1e-5), name
    assert got[5].item() == pytest.approx(_weighted(want, CUSTOM_LAMBDAS), rel=1e-5)


@pytest.mark.parametrize("variant", VARIANTS)
def test_geometry_on_but_no_inputs_given_skips_the_term(variant: str) -> None:
    alignment, batch = _alignment(variant), Batch()
    assert batch.loss(alignment, geometry=False)[1].item() == 0.0
    assert batch.loss(alignment, geometry=True)[1].item() > 0.0


def test_decoders_read_only_the_direction_of_unit_codes() -> None:
    alignment = _alignment("informative")
    codes = torch.rand(6, alignment.latent, generator=torch.Generator().manual_seed(0))
    # float32: normalising c and 7c differs in the last bits, which the decoder carries to
    # outputs near 0 too, so an absolute tolerance (the default rtol alone flaked near 0)
    assert torch.allclose(
        alignment.decode("f_inv", codes), alignment.decode("f_inv", 7 * codes), atol=1e-6
    )
    literal = _alignment("seed-literal")
    assert not torch.allclose(literal.decode("f_inv", codes), literal.decode("f_inv", 7 * codes))


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_total_reaches_all_four_networks(variant: str) -> None:
    alignment, batch = _alignment(variant), Batch()
    grad = alignment.nets.flat_gradient(batch.loss(alignment)[-1])
    offset = 0
    for name, sizes in alignment.nets.sizes.items():
        n = sum(a * b + b for a, b in itertools.pairwise(sizes))
        assert grad[offset : offset + n].abs().sum() > 0, name
        offset += n
    assert offset == grad.numel()
