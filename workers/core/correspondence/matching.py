"""A variable-by-variable starting map from linear fits of both datasets' dynamics.

Fit ``s' ≈ A s + B a + c`` on each side by least squares (normalised units). If the target
is the source with its variables reordered, rescaled and sign-flipped (``x = D Π y``), then
``A_Y = (DΠ)⁻¹ A_X (DΠ)``, so two things survive the change of variables:

* each variable's persistence ``A[j, j]`` (how much of itself it keeps per step);
* each pair's coupling ``|A[j, k] A[k, j]|`` (scales cancel; a position and its velocity
  couple strongly, an irrelevant noise variable with nothing).

Target variables are assigned to source variables by these (Hungarian assignment on the
persistence and the sorted couplings), then refined by pairwise swaps that raise the agreement
of the coupling graphs (a small quadratic-assignment search, in the spirit of a
Gromov-Wasserstein match). Signs follow from the signs of the strong couplings
(``sign A_Y[j, k] = σ_j σ_k sign A_X[πj, πk]``), propagated over a maximum spanning tree.
Each variable's scale matches its data's spread, its offset the mean episode start. The
actions are matched by their columns of ``B`` once the states are. What is returned is a
*start*: :mod:`~workers.core.correspondence.fit` ranks the starts by the dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.sparse.csgraph import breadth_first_order, minimum_spanning_tree

from workers.core.correspondence.affine import AffineMap
from workers.core.knowledge.prepared import PreparedData

RIDGE = 1e-4
"""Ridge of the linear fits (normalised units; keeps constant variables harmless)."""
COUPLINGS_PER_VARIABLE = 4
"""Strongest couplings compared per variable in the assignment's cost."""


@dataclass(frozen=True)
class LinearDynamics:
    """``s' ≈ A s + B a + c``, fitted on one dataset."""

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    c: NDArray[np.float64]

    @property
    def couplings(self) -> NDArray[np.float64]:
        """``sqrt |A[j, k] A[k, j]|`` with a zero diagonal: invariant to rescaling and signs."""
        coupled = np.sqrt(np.abs(self.A * self.A.T))
        np.fill_diagonal(coupled, 0.0)
        return coupled


def fit_linear_dynamics(data: PreparedData) -> LinearDynamics:
    """Least-squares ``A, B, c`` of ``data``'s transitions."""
    s, a = data.obs.astype(np.float64), data.actions.astype(np.float64)
    inputs = np.concatenate([s, a, np.ones((len(s), 1))], axis=1)
    gram = inputs.T @ inputs + RIDGE * len(s) * np.eye(inputs.shape[1])
    weights = np.linalg.solve(gram, inputs.T @ data.next_obs.astype(np.float64)).T
    n, m = s.shape[1], a.shape[1]
    return LinearDynamics(weights[:, :n], weights[:, n : n + m], weights[:, -1])


def _node_features(dynamics: LinearDynamics) -> NDArray[np.float64]:
    couplings = -np.sort(-dynamics.couplings, axis=1)[:, :COUPLINGS_PER_VARIABLE]
    padded = np.zeros((len(couplings), COUPLINGS_PER_VARIABLE))
    padded[:, : couplings.shape[1]] = couplings
    return np.concatenate([np.diag(dynamics.A)[:, None], padded], axis=1)


def _graph_agreement(
    order: NDArray[np.int64], cy: NDArray[np.float64], cx: NDArray[np.float64]
) -> float:
    """``-Σ (C_Y[j, k] - C_X[πj, πk])²`` over the matched target variables ``order``."""
    matched = cy[np.ix_(order, order)]
    return -float(np.sum((matched - cx) ** 2))


def match_states(
    source: LinearDynamics, target: LinearDynamics, sweeps: int = 4
) -> NDArray[np.int64]:
    """For each source variable, the target variable that plays its part (``(|X|,)``).

    Where the target has fewer variables, the source variables left over get ``-1``.
    """
    fx, fy = _node_features(source), _node_features(target)
    cost = np.linalg.norm(fy[:, None, :] - fx[None, :, :], axis=2)  # (|Y|, |X|)
    rows, cols = linear_sum_assignment(cost)
    order = np.full(len(fx), -1, dtype=np.int64)
    order[cols] = rows
    matched = np.flatnonzero(order >= 0)
    if len(matched) < 2:
        return order
    cx = source.couplings[np.ix_(matched, matched)]
    cy = target.couplings
    best = _graph_agreement(order[matched], cy, cx)
    free = [j for j in range(len(fy)) if j not in set(order[matched].tolist())]
    for _ in range(sweeps):
        improved = False
        for p in range(len(matched)):
            for q in [*range(p + 1, len(matched)), *(-1 - np.arange(len(free)))]:
                trial = order[matched].copy()
                if q >= 0:
                    trial[p], trial[q] = trial[q], trial[p]
                else:
                    trial[p], free[-1 - q] = free[-1 - q], int(trial[p])
                score = _graph_agreement(trial, cy, cx)
                if score > best + 1e-12:
                    best, improved = score, True
                    order[matched] = trial
                elif q < 0:
                    free[-1 - q] = int(trial[p])  # undo the exchange with a free variable
        if not improved:
            break
    return order


def relative_signs(
    order: NDArray[np.int64], source: LinearDynamics, target: LinearDynamics
) -> NDArray[np.float64]:
    """±1 per source variable: the sign of its matched target variable, from the couplings.

    ``sign A_Y[j, k] = σ_j σ_k sign A_X[πj, πk]`` fixes ``σ_j σ_k`` for each strong pair; the
    signs are propagated from the strongest pairs (a maximum spanning tree), with ``+1`` at
    each tree's root. A variable coupled with nothing keeps ``+1``.
    """
    matched = np.flatnonzero(order >= 0)
    signs = np.ones(len(order))
    if len(matched) < 2:
        return signs
    ay = target.A[np.ix_(order[matched], order[matched])]
    ax = source.A[np.ix_(matched, matched)]
    strength = np.sqrt(np.abs(ay * ax)) + np.sqrt(np.abs(ay.T * ax.T))
    np.fill_diagonal(strength, 0.0)
    relation = np.sign(ay * ax + ay.T * ax.T)
    tree = minimum_spanning_tree(-strength).toarray()
    tree = (tree != 0) | (tree.T != 0)
    local = np.zeros(len(matched))
    for root in range(len(matched)):
        if local[root] != 0:
            continue
        visit, parents = breadth_first_order(tree.astype(float), root, directed=False)
        local[root] = 1.0
        for node in visit[1:]:
            parent = parents[node]
            local[node] = local[parent] * (relation[node, parent] or 1.0)
    signs[matched] = local
    return signs


MIN_EPISODE_STARTS = 2
"""Episode starts each side needs before offsets are anchored at them."""


def episode_starts(data: PreparedData) -> NDArray[np.float32]:
    """The first state of every episode in ``data`` (rows oldest first).

    A row starts an episode where its state is not the previous row's next state (a reset),
    and the first row does.
    """
    starts = np.ones(len(data.obs), dtype=bool)
    starts[1:] = np.any(data.obs[1:] != data.next_obs[:-1], axis=1)
    return data.obs[starts]


MIN_SPREAD_STARTS = 30
"""Episode starts each side needs before each variable's scale is taken from their spread."""


def _spreads(
    points: NDArray[np.float64], starts: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each variable's spread over all points, and over the episode starts.

    A variable that does not vary at the starts takes its spread over all points there.
    """
    overall: NDArray[np.float64] = points.std(axis=0)
    at_reset = starts.std(axis=0)
    at_starts: NDArray[np.float64] = np.where(
        at_reset > 1e-6 * np.maximum(overall, 1e-12), at_reset, overall
    )
    return overall, at_starts


@dataclass(frozen=True)
class Moments:
    """Both sides' anchors and spreads, computed once for every matching of a pair."""

    source_mean: NDArray[np.float64]
    anchors: tuple[NDArray[np.float64], NDArray[np.float64]]
    """(source, target) mean episode start, or mean point where starts are too few."""
    spreads: tuple[NDArray[np.float64], NDArray[np.float64]]
    """(source, target) spread of all points."""
    start_spreads: tuple[NDArray[np.float64], NDArray[np.float64]] | None
    """(source, target) spread at the starts; ``None`` where either side has too few."""

    @classmethod
    def of(
        cls,
        source: tuple[NDArray[np.floating], NDArray[np.floating] | None],
        target: tuple[NDArray[np.floating], NDArray[np.floating] | None],
    ) -> Moments:
        """The moments of ``(points, episode starts)`` of each side."""
        x, y = np.asarray(source[0], np.float64), np.asarray(target[0], np.float64)
        x_starts = x[:0] if source[1] is None else np.asarray(source[1], np.float64)
        y_starts = y[:0] if target[1] is None else np.asarray(target[1], np.float64)
        fewest = min(len(x_starts), len(y_starts))
        anchored = fewest >= MIN_EPISODE_STARTS
        anchors = (
            x_starts.mean(axis=0) if anchored else x.mean(axis=0),
            y_starts.mean(axis=0) if anchored else y.mean(axis=0),
        )
        (x_all, x_at), (y_all, y_at) = (
            _spreads(x, x_starts) if fewest else (x.std(axis=0), x.std(axis=0)),
            _spreads(y, y_starts) if fewest else (y.std(axis=0), y.std(axis=0)),
        )
        at_starts = (x_at, y_at) if fewest >= MIN_SPREAD_STARTS else None
        return cls(x.mean(axis=0), anchors, (x_all, y_all), at_starts)


def moment_map(
    order: NDArray[np.int64],
    signs: NDArray[np.float64],
    moments: Moments,
    spreads_at_starts: bool = True,
) -> AffineMap:
    """Each source variable from its matched target variable: spread and anchor matched.

    The reset distribution is the one both tasks share whatever their learners did, so both
    moments are taken there where the data has enough resets (:class:`Moments`):

    * the offset puts the mean episode start of one side on the other's (on the HalfCheetah
      twin, offsets from the sampling phases' means left the joint angles off by up to 0.1
      of their range and the source at 0–0.68 of its skill; anchored at the resets,
      0.89–0.99); without ``MIN_EPISODE_STARTS`` starts on both sides, the means of all
      points anchor instead;
    * the scale is the ratio of the two spreads at the starts where both sides have
      ``MIN_SPREAD_STARTS`` of them and ``spreads_at_starts``, else over all points (tasks of
      other morphologies reset with other noise; on the Hopper twin, whose learners
      fall within a hundred steps and then visit different states, the spreads of all
      points were off by up to a factor of 2 and the true matching's dynamics ratio was 2.3;
      at its 96 and 129 starts they were within 10 % and the ratio 0.10, the true map's
      0.09).

    A source variable without a match is held at its mean.
    """
    spreads = moments.spreads
    if spreads_at_starts and moments.start_spreads is not None:
        spreads = moments.start_spreads
    spread_x, spread_y = spreads
    x_anchor, y_anchor = moments.anchors
    rows = np.flatnonzero(order >= 0)
    cols = order[rows]
    safe = np.where(spread_y[cols] > 0, spread_y[cols], 1.0)
    scales = np.where(spread_y[cols] > 0, spread_x[rows] / safe, 0.0) * signs[rows]
    matrix = np.zeros((len(order), len(spread_y)))
    matrix[rows, cols] = scales
    bias = moments.source_mean.copy()
    bias[rows] = x_anchor[rows] - scales * y_anchor[cols]
    return AffineMap(matrix, bias)


DUPLICATE_COSINE = 0.9
"""A target action left over by the assignment whose effect has at least this |cosine| with a
source action's drives that action too (a duplicated actuator): the source action is then
the mean of its inputs."""

ActionGroups = list[list[tuple[int, float]]]
"""Per source action, the target actions ``(index, sign)`` whose mean it receives."""


def match_actions(
    state_map: AffineMap, source: LinearDynamics, target: LinearDynamics
) -> ActionGroups:
    """For each source action, the target actions with the same effect, and their signs.

    Through the state map, a target action's column of ``B`` becomes ``M B_Y[:, l]``; it is
    compared with the source's columns by cosine, and matched by assignment on ``|cos|``. A
    target action the assignment leaves over joins the source action its effect is most
    like, where ``|cos|`` ≥ :data:`DUPLICATE_COSINE`.
    """
    mapped = state_map.matrix @ target.B  # (|X|, |A_Y|): each target action's effect on x
    norm_x = np.linalg.norm(source.B, axis=0) + 1e-12
    norm_y = np.linalg.norm(mapped, axis=0) + 1e-12
    cosine = (source.B.T @ mapped) / (norm_x[:, None] * norm_y[None, :])  # (|A_X|, |A_Y|)
    rows, cols = linear_sum_assignment(-np.abs(cosine))
    groups: ActionGroups = [[] for _ in range(source.B.shape[1])]
    for i, j in zip(rows, cols, strict=True):
        groups[i].append((int(j), -1.0 if cosine[i, j] < 0 else 1.0))
    for left in sorted(set(range(target.B.shape[1])) - {int(c) for c in cols}):
        i = int(np.argmax(np.abs(cosine[:, left])))
        if abs(cosine[i, left]) >= DUPLICATE_COSINE:
            groups[i].append((left, -1.0 if cosine[i, left] < 0 else 1.0))
    return groups


def action_map(groups: ActionGroups, x_dim: int, y_dim: int) -> AffineMap:
    """Source actions as the mean of their target actions, in normalised units.

    A sign-flipped input contributes ``1 - a``; a source action without inputs stays at the
    centre of its box.
    """
    matrix, bias = np.zeros((x_dim, y_dim)), np.full(x_dim, 0.5)
    for i, group in enumerate(groups):
        if not group:
            continue
        for j, sign in group:
            matrix[i, j] = sign / len(group)
        bias[i] = sum(sign < 0 for _, sign in group) / len(group)
    return AffineMap(matrix, bias)


Maps = tuple[AffineMap, AffineMap]
"""A (state, action) pair of maps."""


@dataclass(frozen=True)
class MatchingData:
    """What a variable matching is computed from and turned into maps with."""

    source_dynamics: LinearDynamics
    target_dynamics: LinearDynamics
    moments: Moments
    act_dims: tuple[int, int]
    """(source, target) action sizes."""

    @classmethod
    def of(cls, source: PreparedData, target: PreparedData) -> MatchingData:
        """The linear fits and the moments' inputs of both sides."""
        return cls(
            fit_linear_dynamics(source),
            fit_linear_dynamics(target),
            Moments.of((source.obs, episode_starts(source)), (target.obs, episode_starts(target))),
            (source.act_dim, target.act_dim),
        )

    def state_map(
        self, order: NDArray[np.int64], signs: NDArray[np.float64], at_starts: bool = True
    ) -> AffineMap:
        """:func:`moment_map` of a state matching (``at_starts``: its spreads' rule)."""
        return moment_map(order, signs, self.moments, at_starts)

    def action_groups(self, states: AffineMap) -> ActionGroups:
        """:func:`match_actions` through ``states``."""
        return match_actions(states, self.source_dynamics, self.target_dynamics)

    def action_map(self, groups: ActionGroups) -> AffineMap:
        """:func:`action_map` of an action matching."""
        return action_map(groups, *self.act_dims)


def linear_matching(data: MatchingData) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The state matching of the linear fits: ``(order, signs)`` per source variable."""
    order = match_states(data.source_dynamics, data.target_dynamics)
    return order, relative_signs(order, data.source_dynamics, data.target_dynamics)


def matched_maps_both_ways(source: PreparedData, target: PreparedData) -> tuple[Maps, Maps]:
    """The starting (state, action) maps of ``target`` into ``source``, as matched and negated.

    The matching fixes signs up to one flip per connected group of variables, so the fit
    starts from both: the same matching with every state sign negated. The linear fits and
    the matching are computed once for both.
    """
    data = MatchingData.of(source, target)
    order, signs = linear_matching(data)
    maps = []
    for flip in (1.0, -1.0):
        states = data.state_map(order, signs * flip)
        maps.append((states, data.action_map(data.action_groups(states))))
    return maps[0], maps[1]


def matched_maps(source: PreparedData, target: PreparedData, flip: bool = False) -> Maps:
    """One of :func:`matched_maps_both_ways`' pairs (``flip``: the sign-negated one)."""
    return matched_maps_both_ways(source, target)[1 if flip else 0]
