"""Bounded memory per entry: at most ``MAX_TRANSITIONS`` of a task's transitions are stored.

The seed's sources hold 1M-3M transitions; stored whole, a knowledge base grows by a few
hundred MB per task and every alignment against an entry iterates over all of them. An entry
keeps a subsample instead, chosen by :func:`reward_stratified_rows`: the rows whose rewards
sit at ``m`` evenly spaced ranks of the dataset's reward order, kept in their original
(chronological) order. Whole transitions ``(s, a, r, s')`` are kept, so the source models
still learn real dynamics.

Why by reward rank: everything the similarity reads from an entry is organised by reward.
ReBA pairs source and target points by nearest reward (Eq. 5.10) and Eq. 5.12 compares
reward models, so the subsample keeps the reward distribution's quantiles exactly (to
``1/m``) rather than in expectation, and it is deterministic (no seed, the same entry from
the same data). Its effect on Eq. 5.12, against the full dataset, is measured by
``bench/entry_memory.py`` (``docs/simknot-core.md``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

MAX_TRANSITIONS = 200_000
"""Transitions an entry keeps at most (``docs/simknot-core.md`` gives the measurement)."""


def reward_stratified_rows(rewards: NDArray[np.floating], m: int) -> NDArray[np.int64]:
    """``m`` row indices at evenly spaced reward ranks, ascending (every row if ``n <= m``)."""
    n = len(rewards)
    if m < 1:
        raise ValueError(f"an entry keeps at least one transition, not {m}")
    if n <= m:
        return np.arange(n, dtype=np.int64)
    order = np.argsort(np.asarray(rewards), kind="stable")
    ranks = np.floor((np.arange(m) + 0.5) * n / m).astype(np.int64)
    return np.sort(order[ranks])
