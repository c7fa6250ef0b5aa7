"""Similarity-based data pair matching for the alignment loss (seed §5.1.2, Eq. 5.10).

Every x is paired with the y of nearest reward and every y with the x of nearest reward; the
pairs are the union of both matchings. Since ``W(r^x, r^y) = exp(-|r^x - r^y| / δ²)`` is
monotone in ``|r^x - r^y|``, "arg max W" is "nearest reward": found for all points at once by
sorting one side's rewards and binary-searching the other's, in O(n log n) time and O(n)
memory, never an ``|Dx| × |Dy|`` matrix.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

IndexArray = NDArray[np.int64]


def nearest_reward(queries: NDArray[np.floating], rewards: NDArray[np.floating]) -> IndexArray:
    """For each query reward, the index of the closest value in ``rewards``.

    On an exact midpoint the smaller reward wins; among equal rewards any of their indices.

    Args:
        queries: Rewards to match, ``(m,)``.
        rewards: Rewards to match against, ``(n,)``, n ≥ 1.
    """
    rewards = np.asarray(rewards, dtype=np.float64).ravel()
    queries = np.asarray(queries, dtype=np.float64).ravel()
    if rewards.size == 0:
        raise ValueError("cannot match against an empty set of rewards")
    order = np.argsort(rewards, kind="stable")
    ordered = rewards[order]
    right = np.clip(np.searchsorted(ordered, queries), 1, len(ordered) - 1)
    left = right - 1
    if len(ordered) == 1:
        return np.zeros(len(queries), dtype=np.int64)
    pick_left = np.abs(queries - ordered[left]) <= np.abs(ordered[right] - queries)
    return order[np.where(pick_left, left, right)].astype(np.int64)


def pair_by_nearest_reward(
    rewards_x: NDArray[np.floating], rewards_y: NDArray[np.floating]
) -> tuple[IndexArray, IndexArray]:
    """The pairs ``D(Dx, Dy)`` of Eq. 5.10 as index arrays ``(ix, iy)``.

    Every x appears with its nearest-reward y, every y with its nearest-reward x; a pair
    found from both sides appears once.
    """
    n_x, n_y = len(rewards_x), len(rewards_y)
    ix = np.concatenate([np.arange(n_x), nearest_reward(rewards_y, rewards_x)])
    iy = np.concatenate([nearest_reward(rewards_x, rewards_y), np.arange(n_y)])
    unique = np.unique(ix * np.int64(n_y) + iy)
    return (unique // n_y).astype(np.int64), (unique % n_y).astype(np.int64)
