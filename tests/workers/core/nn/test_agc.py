"""Unit-wise Adaptive Gradient Clipping against its formula, unit by unit with loops."""

import itertools
import math

import pytest
import torch

from workers.core.nn.flat import FlatMLPSet, adaptive_gradient_clip

SIZES = {"a": [3, 4, 2], "b": [2, 3]}
EPS = 1e-3


def _units(sizes: dict[str, list[int]]) -> list[list[int]]:
    """Flat positions of every unit, built from the layout rules, not from ``unit_ids``."""
    units, offset = [], 0
    for layer_sizes in sizes.values():
        for fan_in, fan_out in itertools.pairwise(layer_sizes):
            for j in range(fan_out):  # column j of the row-major (in, out) weight
                units.append([offset + i * fan_out + j for i in range(fan_in)])
            offset += fan_in * fan_out
            units.append(list(range(offset, offset + fan_out)))  # the whole bias
            offset += fan_out
    return units


def _reference(params: list[float], grads: list[float], clipping: float) -> list[float]:
    out = list(grads)
    for unit in _units(SIZES):
        w_norm = math.sqrt(sum(params[p] ** 2 for p in unit))
        g_norm = math.sqrt(sum(grads[p] ** 2 for p in unit))
        limit = clipping * max(w_norm, EPS)
        if g_norm > limit:
            for p in unit:
                out[p] = grads[p] * limit / g_norm
    return out


@pytest.fixture
def case() -> tuple[FlatMLPSet, torch.Tensor, list[list[int]]]:
    nets = FlatMLPSet(SIZES, torch.Generator().manual_seed(0))
    units = _units(SIZES)
    gen = torch.Generator().manual_seed(1)
    grads = torch.randn(nets.flat.numel(), generator=gen, dtype=torch.float64)
    with torch.no_grad():
        nets.flat[units[1]] = 0.0  # a unit with zero weights: only ε lets it move
        nets.flat[units[4]] = 0.0  # the first bias, zeroed too
    grads[units[2]] *= 1e-7  # a unit with a tiny gradient: never clipped
    grads[units[3]] = 0.0  # no gradient at all
    grads[units[6]] *= 1e3  # a huge gradient
    return nets, grads, units


@pytest.mark.parametrize("clipping", [0.01, 0.3, 1.0])
def test_clipping_matches_the_formula_unit_by_unit(case, clipping: float) -> None:
    nets, grads, units = case
    params = nets.flat.double()
    got = adaptive_gradient_clip(params, grads, nets.unit_ids, nets.n_units, clipping, EPS)
    want = _reference(params.tolist(), grads.tolist(), clipping)
    torch.testing.assert_close(got, torch.tensor(want, dtype=torch.float64), rtol=1e-12, atol=0)
    changed = [not torch.equal(got[u], grads[u]) for u in units]
    assert any(changed)  # something was clipped...
    assert not changed[2] and not changed[3]  # ... but never the tiny or absent gradients
    if clipping == 0.01:
        # Zero weights: the unit's gradient norm is capped at λ·ε exactly.
        assert got[units[1]].norm().item() == pytest.approx(clipping * EPS, rel=1e-12)
        assert got[units[4]].norm().item() == pytest.approx(clipping * EPS, rel=1e-12)
        assert not any(torch.equal(got[u], grads[u]) for u in (units[0], units[5], units[6]))


def test_a_clipped_unit_keeps_its_direction_and_lands_on_the_limit(case) -> None:
    nets, grads, units = case
    params = nets.flat.double()
    got = adaptive_gradient_clip(params, grads, nets.unit_ids, nets.n_units, 0.01, EPS)
    unit = units[6]
    limit = 0.01 * max(params[unit].norm().item(), EPS)
    assert got[unit].norm().item() == pytest.approx(limit, rel=1e-12)
    cos = torch.nn.functional.cosine_similarity(got[unit], grads[unit], dim=0)
    assert cos.item() == pytest.approx(1.0, abs=1e-12)


def test_float32_flat_buffer_as_used_in_training(case) -> None:
    nets, grads, _ = case
    g32 = grads.float()
    got = adaptive_gradient_clip(nets.flat, g32, nets.unit_ids, nets.n_units, 0.01)
    want = _reference(nets.flat.tolist(), g32.tolist(), 0.01)
    assert got.dtype == torch.float32
    torch.testing.assert_close(got, torch.tensor(want, dtype=torch.float32), rtol=1e-5, atol=1e-9)
