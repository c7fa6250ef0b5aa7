import numpy as np
import pytest

from tests.workers.core.correspondence.conftest import TwinData
from workers.core.correspondence.fit import DynamicsMapConfig, fit_dynamics_map
from workers.core.correspondence.search import Matching, neighbours, search_matching
from workers.core.stopping import StoppedError

TRUTH = Matching(
    np.array([3, 0, 4, 1], dtype=np.int64),
    np.array([1.0, -1.0, -1.0, 1.0]),
    [[(1, -1.0), (2, 1.0)], [(0, 1.0)]],
)
"""A hidden matching of a 5-variable, 3-action target (variable 2 of the target is noise)."""
DIMS = (5, 3)


def _mismatches(matching: Matching) -> float:
    """A score with one minimum, at TRUTH: how many choices differ from it."""
    states = np.sum(matching.order != TRUTH.order) + np.sum(matching.signs != TRUTH.signs)
    actions = sum(
        len(set(found) ^ set(true))
        for found, true in zip(matching.actions, TRUTH.actions, strict=True)
    )
    return float(states + actions)


def test_the_search_reaches_a_hidden_matching_from_a_scrambled_start() -> None:
    start = Matching(
        np.array([0, 2, 1, 3], dtype=np.int64),  # one noise variable in, every one misplaced
        np.array([1.0, 1.0, 1.0, 1.0]),
        [[(0, -1.0)], [(1, 1.0)]],  # the actions swapped and one input of the first missing
    )
    found = search_matching(start, lambda m: m, _mismatches, DIMS, max_moves=40)  # type: ignore[arg-type, return-value]
    assert found.score == 0.0, found.matching
    assert found.start_score == _mismatches(start) > 0
    assert 0 < found.moves <= 40 and found.evaluations > found.moves


def test_the_search_takes_no_more_moves_than_allowed() -> None:
    start = Matching(np.array([0, 1, 2, 3]), np.ones(4), [[(0, 1.0)], [(1, 1.0)]])
    found = search_matching(start, lambda m: m, _mismatches, DIMS, max_moves=2)  # type: ignore[arg-type, return-value]
    assert found.moves == 2 and found.score == found.start_score - 2


def test_neighbours_are_one_move_away_and_stay_injective() -> None:
    for candidate in neighbours(TRUTH, DIMS):
        used = candidate.order[candidate.order >= 0]
        assert len(set(used.tolist())) == len(used)
        assert 0 < _mismatches(candidate) <= 6  # a swap of the two action groups changes 6


def test_the_search_stops_when_asked() -> None:
    with pytest.raises(StoppedError):
        search_matching(TRUTH, lambda m: m, _mismatches, DIMS, should_stop=lambda: True)  # type: ignore[arg-type, return-value]


def test_the_fit_records_each_matched_starts_search(pendulum_twins: TwinData) -> None:
    target = pendulum_twins.targets["duplicated"]
    source, models = pendulum_twins.source, pendulum_twins.models
    searched = fit_dynamics_map(source, models, target, DynamicsMapConfig(), 0)
    plain = fit_dynamics_map(source, models, target, DynamicsMapConfig(search_moves=0), 0)
    for name in ("matched", "matched-flipped"):
        search = searched.starts[name]["search"]
        assert search["ratio"] <= search["start_ratio"]
        assert "search" not in plain.starts[name]
        assert searched.starts[name]["ratio"] <= plain.starts[name]["ratio"] * 1.5
    assert searched.error.ratio <= plain.error.ratio * 1.5


def test_search_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="search_moves"):
        DynamicsMapConfig(search_moves=-1)
