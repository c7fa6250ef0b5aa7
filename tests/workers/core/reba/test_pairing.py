"""Nearest-reward matching (Eq. 5.10's pairs) against brute force, ties included."""

import numpy as np
import pytest

from workers.core.reba.pairing import nearest_reward, pair_by_nearest_reward


def _gaps(queries: np.ndarray, rewards: np.ndarray) -> np.ndarray:
    return np.abs(queries.astype(np.float64)[:, None] - rewards.astype(np.float64)[None, :])


def _rewards(rng: np.random.Generator, n: int, kind: str) -> np.ndarray:
    if kind == "continuous":
        return rng.random(n)
    if kind == "coarse":  # many duplicates; queries on the 1/8 grid are exact midpoints
        return rng.integers(0, 5, n) * 0.25
    return np.full(n, 0.5)  # every reward equal


def _check_nearest(queries: np.ndarray, rewards: np.ndarray) -> None:
    got = nearest_reward(queries, rewards)
    assert got.dtype == np.int64 and got.shape == (len(queries),)
    assert ((got >= 0) & (got < len(rewards))).all()
    gaps = _gaps(queries, rewards)
    np.testing.assert_array_equal(gaps[np.arange(len(queries)), got], gaps.min(axis=1))


@pytest.mark.parametrize("kind", ["continuous", "coarse", "constant"])
def test_nearest_reward_matches_brute_force(kind: str) -> None:
    rng = np.random.default_rng(0)
    for n_q in (1, 2, 7, 50):
        for n_r in (1, 2, 3, 13, 50):
            rewards = _rewards(rng, n_r, kind)
            queries = rng.integers(-1, 10, n_q) * 0.125 if kind != "continuous" else rng.random(n_q)
            _check_nearest(queries, rewards)
            _check_nearest(rewards, queries)  # the other direction


def test_nearest_reward_on_exact_midpoints_and_outside_the_range() -> None:
    rewards = np.array([0.75, 0.25, 0.25, 0.5])
    queries = np.array([0.375, 0.625, 0.0, 1.0, 0.25, 0.5])
    got = nearest_reward(queries, rewards)
    gaps = _gaps(queries, rewards)
    np.testing.assert_array_equal(gaps[np.arange(6), got], [0.125, 0.125, 0.25, 0.25, 0.0, 0.0])
    assert got[2] in (1, 2) and got[3] == 0 and got[5] == 3


def test_nearest_reward_edge_cases() -> None:
    assert nearest_reward(np.array([0.1, 0.9]), np.array([0.4])).tolist() == [0, 0]
    assert nearest_reward(np.array([]), np.array([0.4, 0.1])).shape == (0,)
    with pytest.raises(ValueError, match="empty"):
        nearest_reward(np.array([0.1]), np.array([]))


def _check_pairs(rx: np.ndarray, ry: np.ndarray) -> None:
    ix, iy = pair_by_nearest_reward(rx, ry)
    assert ix.dtype == np.int64 and iy.dtype == np.int64 and ix.shape == iy.shape
    pairs = set(zip(ix.tolist(), iy.tolist(), strict=True))
    assert len(pairs) == len(ix)  # no pair twice
    assert set(ix.tolist()) == set(range(len(rx)))
    assert set(iy.tolist()) == set(range(len(ry)))
    assert len(ix) <= len(rx) + len(ry)
    gaps = _gaps(rx, ry)
    gap = gaps[ix, iy]
    # Every pair is a nearest-reward match from the x side or from the y side...
    from_x, from_y = gap == gaps.min(axis=1)[ix], gap == gaps.min(axis=0)[iy]
    assert (from_x | from_y).all()
    # ... and every x (every y) has a pair at its minimal reward gap.
    best_x = np.full(len(rx), np.inf)
    np.minimum.at(best_x, ix, gap)
    np.testing.assert_array_equal(best_x, gaps.min(axis=1))
    best_y = np.full(len(ry), np.inf)
    np.minimum.at(best_y, iy, gap)
    np.testing.assert_array_equal(best_y, gaps.min(axis=0))


@pytest.mark.parametrize("kind", ["continuous", "coarse", "constant"])
def test_pairs_match_brute_force(kind: str) -> None:
    rng = np.random.default_rng(1)
    for n_x in (1, 2, 5, 31, 50):
        for n_y in (1, 3, 17, 50):
            rx, ry = _rewards(rng, n_x, kind), _rewards(rng, n_y, kind)
            _check_pairs(rx, ry)
            _check_pairs(ry, rx)


def test_pairs_of_identical_reward_sets_are_the_diagonal() -> None:
    r = np.random.default_rng(2).permutation(20) / 19.0
    ix, iy = pair_by_nearest_reward(r, r)
    np.testing.assert_array_equal(ix, np.arange(20))
    np.testing.assert_array_equal(iy, np.arange(20))


def test_large_inputs_are_matched_correctly() -> None:
    """200k x 50k: a quadratic method would need a 10^10-cell matrix; checked on a sample."""
    rng = np.random.default_rng(3)
    rx = rng.random(200_000).astype(np.float32)
    ry = np.round(rng.random(50_000), 3).astype(np.float32)  # duplicates in the target
    ix, iy = pair_by_nearest_reward(rx, ry)
    assert len(np.unique(ix)) == len(rx) and len(np.unique(iy)) == len(ry)
    assert len(ix) <= len(rx) + len(ry)
    rx64, ry64 = rx.astype(np.float64), ry.astype(np.float64)
    sample = rng.choice(len(ix), 100, replace=False)
    for i, j in zip(ix[sample], iy[sample], strict=True):
        gap = abs(rx64[i] - ry64[j])
        assert gap == np.abs(ry64 - rx64[i]).min() or gap == np.abs(rx64 - ry64[j]).min()
    _check_nearest(rx[rng.choice(len(rx), 200, replace=False)], ry)
    _check_nearest(ry[rng.choice(len(ry), 50, replace=False)], rx)
