"""A local search over variable matchings, scored by the source's transition model.

The linear fits of :mod:`~workers.core.correspondence.matching` tell most variables apart,
but not all: on Hopper, whose sampling-phase episodes end within a few dozen steps of
contact, they matched the state variables wrongly on every seed while the source's
transition model ``Φ̂_X`` separates the true map (dynamics ratio 0.13) from the matched one
(5.1) by a factor of 40. So the matching is refined by the model itself: a hill climb over
the discrete choices (which target variable plays each source variable, and its sign; which
target actions drive each source action, and their signs), each candidate scored by its
dynamics ratio (:mod:`~workers.core.correspondence.dynamics_error`) on the fitted rows. Each
candidate's maps are the matching's moments (:func:`~...matching.moment_map`), so the scores
compare structures, not fitted scales.

Moves, in this order; the first that lowers the score is taken and the scan starts again
from the new matching, until no move improves or ``max_moves`` were taken:

* **swap** two source state variables' target variables, with each of the four sign pairs;
* **replace** a source variable's target variable with an unmatched one (both signs): where
  the target has extra variables, a noise variable matched by the fits is swapped out;
* **flip** one state variable's sign;
* **swap** two source actions' target actions, **flip** one action's sign, **join** an unused
  target action to a source action (a duplicated actuator's second input) or **part** one
  from a source action that has several.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from workers.core.correspondence.matching import ActionGroups, Maps
from workers.core.stopping import StopCheck, StoppedError


@dataclass(frozen=True)
class Matching:
    """The discrete part of a variable-by-variable map."""

    order: NDArray[np.int64]
    """Per source state variable, its target variable (``-1``: none, held at its mean)."""
    signs: NDArray[np.float64]
    """Per source state variable, ±1."""
    actions: ActionGroups
    """Per source action, the target actions ``(index, sign)`` whose mean it receives."""

    def key(self) -> tuple[object, ...]:
        """A hashable form (the search skips candidates it has scored)."""
        groups = tuple(tuple(group) for group in self.actions)
        return (tuple(self.order.tolist()), tuple(self.signs.tolist()), groups)


@dataclass(frozen=True)
class SearchResult:
    """Where the search ended."""

    matching: Matching
    maps: Maps
    score: float
    """The dynamics ratio of :attr:`maps` on the fitted rows."""
    start_score: float
    evaluations: int
    moves: int


def _state_swaps(m: Matching) -> Iterator[Matching]:
    n = len(m.order)
    for p in range(n):
        for q in range(p + 1, n):
            if m.order[p] < 0 and m.order[q] < 0:
                continue
            order = m.order.copy()
            order[p], order[q] = order[q], order[p]
            for sp in (1.0, -1.0):
                for sq in (1.0, -1.0):
                    signs = m.signs.copy()
                    signs[p], signs[q] = m.signs[q] * sp, m.signs[p] * sq
                    yield replace(m, order=order, signs=signs)


def _state_replacements(m: Matching, y_dim: int) -> Iterator[Matching]:
    free = sorted(set(range(y_dim)) - set(m.order.tolist()))
    for p in range(len(m.order)):
        for j in free:
            for sign in (1.0, -1.0):
                order, signs = m.order.copy(), m.signs.copy()
                order[p], signs[p] = j, sign
                yield replace(m, order=order, signs=signs)


def _state_flips(m: Matching) -> Iterator[Matching]:
    for p in range(len(m.order)):
        if m.order[p] >= 0:
            signs = m.signs.copy()
            signs[p] = -signs[p]
            yield replace(m, signs=signs)


def _action_moves(m: Matching, a_dim: int) -> Iterator[Matching]:
    groups = m.actions
    used = {j for group in groups for j, _ in group}
    for i in range(len(groups)):
        for k in range(i + 1, len(groups)):
            swapped = list(groups)
            swapped[i], swapped[k] = groups[k], groups[i]
            yield replace(m, actions=swapped)
        if groups[i]:
            flipped = list(groups)
            flipped[i] = [(j, -sign) for j, sign in groups[i]]
            yield replace(m, actions=flipped)
        for j in sorted(set(range(a_dim)) - used):  # a duplicated actuator's left-over input
            for sign in (1.0, -1.0):
                joined = list(groups)
                joined[i] = [*groups[i], (j, sign)]
                yield replace(m, actions=joined)
        if len(groups[i]) > 1:
            for left in range(len(groups[i])):
                parted = list(groups)
                parted[i] = [pair for n, pair in enumerate(groups[i]) if n != left]
                yield replace(m, actions=parted)


def neighbours(m: Matching, dims: tuple[int, int]) -> Iterator[Matching]:
    """Every matching one move away from ``m`` (``dims``: the target's state and action sizes)."""
    y_dim, a_dim = dims
    yield from _state_flips(m)
    yield from _action_moves(m, a_dim)
    yield from _state_swaps(m)
    yield from _state_replacements(m, y_dim)


def search_matching(
    start: Matching,
    maps_of: Callable[[Matching], Maps],
    score_of: Callable[[Maps], float],
    dims: tuple[int, int],
    max_moves: int = 40,
    should_stop: StopCheck | None = None,
) -> SearchResult:
    """Hill-climb from ``start`` on ``score_of(maps_of(matching))`` (lower is better).

    Raises:
        StoppedError: ``should_stop`` said so between moves.
    """
    best, best_maps = start, maps_of(start)
    best_score = start_score = score_of(best_maps)
    seen = {start.key()}
    evaluations, moves = 1, 0
    while moves < max_moves:
        if should_stop is not None and should_stop():
            raise StoppedError("the matching search was stopped")
        improved = False
        for candidate in neighbours(best, dims):
            key = candidate.key()
            if key in seen:
                continue
            seen.add(key)
            maps = maps_of(candidate)
            score = score_of(maps)
            evaluations += 1
            if score < best_score - 1e-9:
                best, best_maps, best_score, improved = candidate, maps, score, True
                moves += 1
                break
        if not improved:
            break
    return SearchResult(best, best_maps, best_score, start_score, evaluations, moves)
