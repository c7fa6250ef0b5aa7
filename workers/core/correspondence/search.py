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

* **toggle** where the scales come from: the spreads at the episode starts or of all points;
* **swap** two source actions' target actions, **flip** one action's sign, **join** an unused
  target action to a source action (a duplicated actuator's second input), and **part** one
  from a source action that has several or **flip** that one alone;
* where the source has position–velocity pairs (:mod:`~.kinematics`), **flip** a pair (both
  of its signs), **swap** two pairs' target variables (each pair flipped or not), or move a
  pair onto a target pair that no source pair holds whole (both signs; whoever held its
  members takes the pair's old ones); paired variables move only in pairs, which keeps what
  the kinematics already fixed, or one at a time onto target variables the target's data
  pairs with nothing;
* **flip** one unpaired variable's sign, **swap** two unpaired variables' targets (with each
  of the four sign pairs), or **replace** one's target variable with an unmatched one (both
  signs: where the target has extra variables, a noise variable matched by the fits is
  swapped out).

Each state move is tried twice: with the actions as they are, and with the actions its state
map implies (``actions_of``), since a wrong state map also misleads the action matching.
From the best end, random kicks restart the climb (an iterated local search).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from workers.core.correspondence.kinematics import KinematicPair, assign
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
    spreads_at_starts: bool = True
    """Whether the scales come from the spreads at the episode starts (where there are
    enough) or over all points (:func:`~...matching.moment_map`): a twin resets as its task
    does, another morphology with other noise."""

    def key(self) -> tuple[object, ...]:
        """A hashable form (the search scores each candidate once)."""
        groups = tuple(tuple(group) for group in self.actions)
        order, signs = tuple(self.order.tolist()), tuple(self.signs.tolist())
        return (order, signs, groups, self.spreads_at_starts)


@dataclass(frozen=True)
class SearchSpace:
    """What the search moves through and how it scores a matching (lower is better)."""

    maps_of: Callable[[Matching], Maps]
    score_of: Callable[[Maps], float]
    dims: tuple[int, int]
    """The target's state and action sizes."""
    pairs: Sequence[KinematicPair] = ()
    """The source's position–velocity pairs, moved together."""
    target_pairs: Sequence[KinematicPair] = ()
    """The target's pairs, which a source pair may be moved to as a whole."""
    actions_of: Callable[[Matching], ActionGroups] | None = None
    """The action matching a state matching implies (the linear fits' ``B`` through its
    state map); each state move is also tried with it, as actions follow the states."""


@dataclass(frozen=True)
class SearchResult:
    """Where the search ended."""

    matching: Matching
    maps: Maps
    score: float
    """The score of :attr:`maps`."""
    start_score: float
    evaluations: int
    moves: int
    """Improving moves taken, over every climb."""
    kicks_kept: int = 0
    """Kicks whose climb ended below the best before it."""


def _state_swaps(m: Matching, paired: set[int]) -> Iterator[Matching]:
    n = len(m.order)
    for p in range(n):
        for q in range(p + 1, n):
            if (m.order[p] < 0 and m.order[q] < 0) or p in paired or q in paired:
                continue
            order = m.order.copy()
            order[p], order[q] = order[q], order[p]
            for sp in (1.0, -1.0):
                for sq in (1.0, -1.0):
                    signs = m.signs.copy()
                    signs[p], signs[q] = m.signs[q] * sp, m.signs[p] * sq
                    yield replace(m, order=order, signs=signs)


def _state_replacements(m: Matching, y_dim: int, paired: set[int]) -> Iterator[Matching]:
    free = sorted(set(range(y_dim)) - set(m.order.tolist()))
    for p in sorted(set(range(len(m.order))) - paired):
        for j in free:
            for sign in (1.0, -1.0):
                order, signs = m.order.copy(), m.signs.copy()
                order[p], signs[p] = j, sign
                yield replace(m, order=order, signs=signs)


def _state_flips(m: Matching, paired: set[int]) -> Iterator[Matching]:
    for p in range(len(m.order)):
        if m.order[p] >= 0 and p not in paired:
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
            for member in range(len(groups[i])):
                parted, one_flipped = list(groups), list(groups)
                parted[i] = [pair for n, pair in enumerate(groups[i]) if n != member]
                one_flipped[i] = [
                    (j, -sign if n == member else sign) for n, (j, sign) in enumerate(groups[i])
                ]
                yield replace(m, actions=parted)
                yield replace(m, actions=one_flipped)


def _pair_moves(m: Matching, pairs: Sequence[KinematicPair]) -> Iterator[Matching]:
    members = [(pair.position, pair.velocity) for pair in pairs]
    for p, v in members:
        signs = m.signs.copy()
        signs[[p, v]] *= -1.0
        yield replace(m, signs=signs)
    for first, (p1, v1) in enumerate(members):
        for p2, v2 in members[first + 1 :]:
            order = m.order.copy()
            order[[p1, v1, p2, v2]] = m.order[[p2, v2, p1, v1]]
            for flip_1 in (1.0, -1.0):
                for flip_2 in (1.0, -1.0):
                    signs = m.signs.copy()
                    signs[[p1, v1]] = m.signs[[p2, v2]] * flip_1
                    signs[[p2, v2]] = m.signs[[p1, v1]] * flip_2
                    yield replace(m, order=order, signs=signs)


def _pair_retargets(m: Matching, space: SearchSpace, paired: set[int]) -> Iterator[Matching]:
    """Each source pair onto each target pair no source pair holds whole, both signs.

    Whoever held the target pair's members takes the pair's old ones; a displaced unpaired
    variable may instead take any unused target variable (both signs), so that a pair the
    fits had put on a noise variable does not hand the noise to a variable it matched right
    (HalfCheetah padded: the pitch on a noise variable, the forward velocity on the pitch).
    """
    held = {(int(m.order[p.position]), int(m.order[p.velocity])) for p in space.pairs}
    for pair in space.pairs:
        for onto in space.target_pairs:
            if (onto.position, onto.velocity) in held:
                continue  # held whole by a source pair: the pair swaps move it
            order = m.order.copy()
            assign(order, pair.position, onto.position)
            assign(order, pair.velocity, onto.velocity)
            displaced = [
                int(i) for i in np.flatnonzero(order != m.order)
                if int(i) not in paired
            ]  # fmt: skip
            unused = sorted(set(range(space.dims[0])) - set(order.tolist()))
            for sign in (1.0, -1.0):
                signs = m.signs.copy()
                signs[pair.position] = sign
                signs[pair.velocity] = sign * pair.sign * onto.sign
                yield replace(m, order=order, signs=signs)
                for i, j, other in itertools.product(displaced, unused, (1.0, -1.0)):
                    repaired, repaired_signs = order.copy(), signs.copy()
                    repaired[i], repaired_signs[i] = j, other
                    yield replace(m, order=repaired, signs=repaired_signs)


def _member_moves(m: Matching, space: SearchSpace) -> Iterator[Matching]:
    """A member of a source pair that sits on no target pair onto an unpaired target variable.

    The target's data may not show a pair the source's does (HalfCheetah's root pitch on some
    seeds); such a pair's members move one at a time, onto target variables the target pairs
    with nothing (taking it from whoever held it, both signs).
    """
    in_target_pairs = {i for pair in space.target_pairs for i in (pair.position, pair.velocity)}
    unpaired = sorted(set(range(space.dims[0])) - in_target_pairs)
    whole = {(pair.position, pair.velocity) for pair in space.target_pairs}
    loose = [  # source pairs not sitting on a target pair: only those split
        i
        for pair in space.pairs
        if (int(m.order[pair.position]), int(m.order[pair.velocity])) not in whole
        for i in (pair.position, pair.velocity)
    ]
    for i in loose:
        for j in unpaired:
            if j == m.order[i]:
                continue
            order = m.order.copy()
            assign(order, i, j)
            for sign in (1.0, -1.0):
                signs = m.signs.copy()
                signs[i] = sign
                holder = np.flatnonzero(m.order == j)
                if len(holder):
                    signs[holder[0]] = m.signs[i]
                yield replace(m, order=order, signs=signs)


def neighbours(m: Matching, space: SearchSpace) -> Iterator[Matching]:
    """Every matching one move away from ``m`` in ``space`` (pair moves first)."""
    y_dim, a_dim = space.dims
    paired = {i for pair in space.pairs for i in (pair.position, pair.velocity)}
    yield replace(m, spreads_at_starts=not m.spreads_at_starts)
    yield from _action_moves(m, a_dim)
    state_moves = (
        _pair_moves(m, space.pairs),
        _pair_retargets(m, space, paired),
        _member_moves(m, space),
        _state_flips(m, paired),
        _state_swaps(m, paired),
        _state_replacements(m, y_dim, paired),
    )
    for moves in state_moves:
        for moved in moves:
            yield moved
            if space.actions_of is not None:
                yield replace(moved, actions=space.actions_of(moved))


class _Climber:
    """Hill climbs through one space, each matching scored once."""

    def __init__(self, space: SearchSpace, should_stop: StopCheck | None) -> None:
        self.space, self.should_stop = space, should_stop
        self.scores: dict[tuple[object, ...], float] = {}

    def score(self, matching: Matching) -> float:
        key = matching.key()
        if key not in self.scores:
            self.scores[key] = self.space.score_of(self.space.maps_of(matching))
        return self.scores[key]

    def climb(self, start: Matching, max_moves: int) -> tuple[Matching, float, int]:
        """The first-improvement climb from ``start``: (end, its score, moves taken)."""
        best, best_score, moves = start, self.score(start), 0
        while moves < max_moves:
            if self.should_stop is not None and self.should_stop():
                raise StoppedError("the matching search was stopped")
            for candidate in neighbours(best, self.space):
                score = self.score(candidate)
                if score < best_score - 1e-9:
                    best, best_score, moves = candidate, score, moves + 1
                    break
            else:
                break
        return best, best_score, moves


KICK_MOVES = 2
"""Random moves of one kick."""


def search_matching(
    start: Matching,
    space: SearchSpace,
    max_moves: int = 40,
    kicks: int = 0,
    rng: np.random.Generator | None = None,
    should_stop: StopCheck | None = None,
) -> SearchResult:
    """Hill-climb from ``start``, then ``kicks`` times from a random jump off the best.

    An iterated local search (basin hopping): each kick makes :data:`KICK_MOVES` random moves
    from the best matching so far and climbs again (``max_moves`` per climb); the best end
    is kept. On Hopper's twin the first climb stopped at a dynamics ratio of 0.46 or 1.2,
    the true matching's is 0.10.

    Raises:
        StoppedError: ``should_stop`` said so between moves.
    """
    climber = _Climber(space, should_stop)
    start_score = climber.score(start)
    best, best_score, moves = climber.climb(start, max_moves)
    rng = rng if rng is not None else np.random.default_rng(0)
    kept = 0
    for _ in range(kicks):
        jumped = best
        for _ in range(KICK_MOVES):
            options = list(neighbours(jumped, space))
            jumped = options[int(rng.integers(len(options)))]
        end, score, taken = climber.climb(jumped, max_moves)
        moves += taken
        if score < best_score - 1e-9:
            best, best_score, kept = end, score, kept + 1
    return SearchResult(
        best, space.maps_of(best), best_score, start_score, len(climber.scores), moves, kept
    )
