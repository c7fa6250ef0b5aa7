import numpy as np
import pytest

from tests.workers.core.correspondence.conftest import TwinData
from workers.core.correspondence.affine import AffineMap
from workers.core.correspondence.fit import DynamicsMapConfig, fit_dynamics_map
from workers.core.correspondence.kinematics import KinematicPair
from workers.core.correspondence.matching import Maps, action_map
from workers.core.correspondence.search import (
    Matching,
    SearchSpace,
    neighbours,
    search_matching,
)
from workers.core.stopping import StoppedError

TRUTH = Matching(
    np.array([3, 0, 4, 1], dtype=np.int64),
    np.array([1.0, -1.0, -1.0, 1.0]),
    [[(1, -1.0), (2, 1.0)], [(0, 1.0)]],
)
"""A hidden matching of a 5-variable, 3-action target (variable 2 of the target is noise)."""
DIMS = (5, 3)


def _maps(matching: Matching) -> Maps:
    """A matching as the plain signed selection it stands for (no moments)."""
    states = np.zeros((len(matching.order), DIMS[0]))
    for i, j in enumerate(matching.order):
        if j >= 0:
            states[i, j] = matching.signs[i]
    return AffineMap(states, np.zeros(len(states))), action_map(matching.actions, 2, DIMS[1])


def _mismatches(maps: Maps) -> float:
    """A score with one minimum, at TRUTH: how many entries of the maps differ from it."""
    truth = _maps(TRUTH)
    return float(
        sum(np.sum(~np.isclose(m.matrix, t.matrix)) for m, t in zip(maps, truth, strict=True))
    )


SPACE = SearchSpace(_maps, _mismatches, DIMS)


def test_the_search_reaches_a_hidden_matching_from_a_scrambled_start() -> None:
    start = Matching(
        np.array([0, 2, 1, 3], dtype=np.int64),  # one noise variable in, every one misplaced
        np.array([1.0, 1.0, 1.0, 1.0]),
        [[(0, -1.0)], [(1, 1.0)]],  # the actions swapped and one input of the first missing
    )
    found = search_matching(start, SPACE, max_moves=40)
    assert found.score == 0.0, found.matching
    assert found.start_score == _mismatches(_maps(start)) > 0
    assert 0 < found.moves <= 40 and found.evaluations > found.moves


def test_the_search_takes_no_more_moves_than_allowed() -> None:
    start = Matching(np.arange(4), np.ones(4), [[(0, 1.0)], [(1, 1.0)]])
    found = search_matching(start, SPACE, max_moves=2)
    assert found.moves == 2 and found.score < found.start_score


def test_kicks_climb_again_from_the_best_and_keep_it() -> None:
    start = Matching(np.arange(4), np.ones(4), [[(0, 1.0)], [(1, 1.0)]])
    rng = np.random.default_rng(0)
    found = search_matching(start, SPACE, max_moves=3, kicks=6, rng=rng)
    assert found.score <= search_matching(start, SPACE, max_moves=3).score
    assert 0 <= found.kicks_kept <= 6


def test_neighbours_stay_injective_and_move_pairs_together() -> None:
    pairs = [KinematicPair(0, 2, 1.0)]  # sitting on the target pair (3, 4)
    space = SearchSpace(_maps, _mismatches, DIMS, pairs, [KinematicPair(3, 4, 1.0)])
    candidates = list(neighbours(TRUTH, space))
    assert candidates
    for candidate in candidates:
        used = candidate.order[candidate.order >= 0]
        assert len(set(used.tolist())) == len(used)
        moved = candidate.order != TRUTH.order
        assert moved[0] == moved[2]  # a paired variable moves only with its partner
        flipped = candidate.signs != TRUTH.signs
        assert flipped[0] == flipped[2] or moved[0]


def test_state_moves_are_also_tried_with_the_actions_they_imply() -> None:
    implied = [[(2, 1.0)], [(0, -1.0)]]
    space = SearchSpace(_maps, _mismatches, DIMS, actions_of=lambda m: implied)
    candidates = list(neighbours(TRUTH, space))
    with_implied = [c for c in candidates if c.actions == implied]
    state_moved = [c for c in candidates if not np.array_equal(c.order, TRUTH.order)]
    assert with_implied and len(with_implied) >= len(state_moved) // 2


def test_the_search_stops_when_asked() -> None:
    with pytest.raises(StoppedError):
        search_matching(TRUTH, SPACE, should_stop=lambda: True)


def test_the_fit_records_each_matched_starts_search(pendulum_twins: TwinData) -> None:
    target = pendulum_twins.targets["duplicated"]
    source, models = pendulum_twins.source, pendulum_twins.models
    searched = fit_dynamics_map(source, models, target, DynamicsMapConfig(), 0)
    plain = fit_dynamics_map(source, models, target, DynamicsMapConfig(search_moves=0), 0)
    for name in ("matched", "matched-flipped"):
        search = searched.starts[name]["search"]
        assert search["ratio"] <= search["start_ratio"]
        assert "search" not in plain.starts[name]
    assert searched.error.ratio <= plain.error.ratio * 1.5


def test_search_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="search_moves"):
        DynamicsMapConfig(search_kicks=-1)


def test_a_pair_moves_onto_a_target_pair_that_no_source_pair_holds() -> None:
    # Source pair (0, 2) sits on target variables (3, 4), which are no pair; target pair
    # (0, 1) is held by nobody whole: a move puts the source pair there, both signs.
    matching = Matching(np.array([3, 0, 4, 1]), np.ones(4), [[(0, 1.0)], [(1, 1.0)]])
    space = SearchSpace(
        _maps, _mismatches, DIMS, [KinematicPair(0, 2, 1.0)], [KinematicPair(0, 1, -1.0)]
    )
    moved = [c for c in neighbours(matching, space) if c.order[0] == 0 and c.order[2] == 1]
    assert {(c.signs[0], c.signs[2]) for c in moved} >= {(1.0, -1.0), (-1.0, 1.0)}
    holders_took_old = [c for c in moved if sorted(c.order.tolist()) == [0, 1, 3, 4]]
    assert holders_took_old  # source 1 took target 3, source 3 target 4 (the pair's old ones)
    # ... or a displaced unpaired holder took the unused target variable 2 instead
    assert any(2 in c.order.tolist() for c in moved)


def test_a_loose_pairs_member_moves_alone_onto_an_unpaired_target_variable() -> None:
    # Source pair (0, 2) sits on (3, 4), which the target does not pair; the target pairs
    # (0, 1) only. Its members move one at a time onto 2, 3 or 4 (never onto 0 or 1).
    matching = Matching(np.array([3, 0, 4, 1]), np.ones(4), [[(0, 1.0)], [(1, 1.0)]])
    pairs, target_pairs = [KinematicPair(0, 2, 1.0)], [KinematicPair(0, 1, 1.0)]
    space = SearchSpace(_maps, _mismatches, DIMS, pairs, target_pairs)
    alone = [
        c for c in neighbours(matching, space)
        if (c.order[0] != 3) != (c.order[2] != 4) and c.order[1] == 0 and c.order[3] == 1
    ]  # fmt: skip
    assert alone and {int(c.order[0]) for c in alone} | {int(c.order[2]) for c in alone} <= {
        2,
        3,
        4,
    }
