"""Position–velocity pairs: the kinematic structure a change of variables keeps.

MuJoCo integrates each position from its new velocity (semi-implicit Euler, over the task's
frame skip), so a position's change ``s'_p − s_p`` is almost a multiple of its velocity's
next value ``s'_v``; a reordering, rescaling or sign flip keeps ``|corr(Δs_p, s'_v)|``. On
Hopper's sampling phase the five pairs stand at 0.95–0.998 on the source and 0.89–0.998 on
its shuffled twin, and every other pair at most 0.54. A matching that keeps pairs together
(a source position's partner from its target position's partner) is what the search of
:mod:`~workers.core.correspondence.search` moves, pair by pair.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from workers.core.knowledge.prepared import PreparedData

KINEMATIC_CORRELATION = 0.85
"""``|corr(Δs_p, s'_v)|`` at or above which ``(p, v)`` is a position–velocity pair."""


class KinematicPair(NamedTuple):
    """A position, the velocity it integrates, and the sign of their correlation."""

    position: int
    velocity: int
    sign: float


def kinematic_pairs(data: PreparedData) -> list[KinematicPair]:
    """The position–velocity pairs of ``data``, strongest first, each variable in one at most."""
    change, following = data.next_obs - data.obs, data.next_obs
    n = data.obs.shape[1]
    with np.errstate(invalid="ignore", divide="ignore"):
        joint = np.corrcoef(np.concatenate([change, following], axis=1).T.astype(np.float64))
    correlation = np.nan_to_num(np.atleast_2d(joint)[:n, n:])
    np.fill_diagonal(correlation, 0.0)
    pairs: list[KinematicPair] = []
    used: set[int] = set()
    for flat in np.argsort(-np.abs(correlation), axis=None):
        p, v = divmod(int(flat), n)
        if abs(correlation[p, v]) < KINEMATIC_CORRELATION:
            break
        if p in used or v in used:
            continue
        pairs.append(KinematicPair(p, v, float(np.sign(correlation[p, v]))))
        used.update((p, v))
    return pairs


def _target_pair_of(
    matched: tuple[int, int], target_pairs: list[KinematicPair]
) -> KinematicPair | None:
    """The target pair that either matched variable belongs to (the position's first)."""
    for variable in matched:
        for pair in target_pairs:
            if variable in (pair.position, pair.velocity):
                return pair
    return None


def assign(order: NDArray[np.int64], source_variable: int, target_variable: int) -> None:
    """Give ``target_variable`` to ``source_variable``; whoever held it takes the old one."""
    holder = np.flatnonzero(order == target_variable)
    if len(holder):
        order[holder[0]] = order[source_variable]
    order[source_variable] = target_variable


def keep_pairs_together(
    order: NDArray[np.int64],
    signs: NDArray[np.float64],
    source_pairs: list[KinematicPair],
    target_pairs: list[KinematicPair],
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """``(order, signs)`` with each source pair matched to one whole target pair.

    Where either member of a source pair is matched to a member of a target pair, the source
    position takes the target position and the source velocity the target velocity (from
    whichever source variables held them), and the velocity's sign is the one that keeps the
    correlations' signs: ``σ_v = σ_p · sign_X · sign_Y``. Source pairs are visited strongest
    first; a target pair goes to one source pair.
    """
    order, signs = order.copy(), signs.copy()
    taken: set[int] = set()  # target pairs (by position) already given to a source pair
    for pair in source_pairs:
        partner = _target_pair_of((order[pair.position], order[pair.velocity]), target_pairs)
        if partner is None or partner.position in taken:
            continue
        taken.add(partner.position)
        assign(order, pair.position, partner.position)
        assign(order, pair.velocity, partner.velocity)
        signs[pair.velocity] = signs[pair.position] * pair.sign * partner.sign
    return order, signs
