"""The ReBA stacking benchmark: its stacked loss mirrors the real one, and it reports both."""

from __future__ import annotations

import pytest
import torch

from bench.reba_stacking import compare_shape, random_batch, stacked_gradients, stacked_layers
from workers.core.reba.alignment import SpaceAlignment
from workers.core.reba.config import ReBAConfig

SMALL = ReBAConfig(hidden_sizes=(16, 16), batch_size=32, geometry_points=24)


@pytest.mark.parametrize("unit_codes", [True, False])
def test_the_stacked_terms_and_gradients_are_each_members_own(unit_codes: bool) -> None:
    torch.set_num_threads(1)
    config = ReBAConfig(**{**SMALL.to_dict(), "unit_codes": unit_codes})
    members = [SpaceAlignment(5, 3, config, seed) for seed in range(3)]
    batch = random_batch(3, 5, 3, config.batch_size, config.geometry_points, seed=1)
    layers, leaves = stacked_layers(members)
    terms, grads = stacked_gradients(layers, leaves, config, batch)
    assert terms.shape == (3, 6) and grads.shape == (3, members[0].nets.flat.numel())
    row = compare_shape(5, 3, 3, updates=1, repeats=1, config=config)
    # The mirror computes Eq. 5.14, not another loss.
    assert row["largest_gradient_difference"] < 1e-5
    assert len(row["terms_equal"]) == len(row["gradients_equal"]) == 3
    assert min(row["members_ms"], row["stacked_ms"], row["update_ms"]) > 0


def test_a_member_changes_only_its_own_row() -> None:
    config = SMALL
    members = [SpaceAlignment(4, 2, config, seed) for seed in range(2)]
    batch = random_batch(2, 4, 2, config.batch_size, config.geometry_points, seed=2)
    before = stacked_gradients(*stacked_layers(members), config, batch)[1]
    with torch.no_grad():
        members[1].nets.flat.mul_(1.5)
    after = stacked_gradients(*stacked_layers(members), config, batch)[1]
    assert torch.equal(before[0], after[0]) and not torch.equal(before[1], after[1])
