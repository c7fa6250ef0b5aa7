"""``bench.identity_maps`` on a tiny twin: both identities scored and acted through."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench.identity_maps import measure, out_of_range
from workers.core.envs.bounds import Bounds

pytestmark = pytest.mark.slow


def test_out_of_range_is_the_share_of_the_targets_range_outside_the_sources() -> None:
    source = Bounds(np.array([0.0, 0.0]), np.array([1.0, 1.0]), ("data", "data"))
    target = Bounds(np.array([0.5, 0.0]), np.array([1.5, 0.5]), ("data", "data"))
    assert out_of_range(source, target) == pytest.approx((0.5 + 0.0) / 2)
    assert out_of_range(source, source) == 0.0


def test_both_identities_are_scored_and_acted_through(kb_path: Path) -> None:
    result = measure("ip-dense", kb_path, seed=0, budget="smoke", episodes=1)
    assert result["rows"] == 300  # the smoke budget's sampling period
    assert set(result["scores"]) == {"collapse", "identity", "identity_env"}
    assert all(0.0 < s <= 1.0 for s in result["scores"].values())
    assert set(result["returns"]) == {"identity", "identity_env", "random", "constant"}
    assert all(r > 0 for r in result["returns"].values())  # IP's dense reward: alive steps
    assert 0.0 <= result["out_of_source_range"] <= 1.0
