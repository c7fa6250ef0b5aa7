"""Candidate maps beside ReBA's: the env-unit identity and the dynamics-consistent fit.

Algorithm 1 acts through the learned alignment of the most similar source. Between two tasks
whose state spaces and action spaces have the same sizes, the identity in the environment's
units (``x = norm_X(denorm_Y(y))``: the same point, each side normalised with its own bounds)
is a map too, and Eq. 5.12 already scores it with the same models and data as the
``identity_env`` reference (:mod:`workers.core.similarity.references`). With the budget's
``identity_candidate`` (on by default, off for the seed-literal variant), a pair's similarity is
the better of the two maps' scores, and Algorithm 2 acts through the map that won: through the
identity, the source policy acts on its twin exactly as on its own task. The seed is silent
(its maps are always learned); the measurements that decided it are in
``docs/simknot-core.md``: between two runs of one task ReBA's map carries none of the source's
skill (a HalfCheetah source that runs at 1,187 acts at −256 through it).

Where the spaces only happen to have the same sizes (Walker2d and HalfCheetah: 17 state and 6
action variables each), the identity competes like any map.

Eq. 5.12 alone cannot tell a right map from a wrong one: on a twin with its observation
reordered and rescaled, ReBA's map scored as the identity does (0.88) and the source acted
through it as a random policy. With the budget's ``dynamics_map`` on, a pair also fits the
dynamics-consistent affine maps (:mod:`workers.core.correspondence`) and records every
candidate's dynamics error; the map whose transitions agree best with the source's model then
wins (:func:`map_by_dynamics`), and the pair's similarity is Eq. 5.12 through it. Without
dynamics errors (the ``seed`` mode, the seed-literal variant, results recorded before), the
best Eq. 5.12 score wins, as before.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import replace

from workers.core.dataset import DatasetBounds
from workers.core.similarity.dynamics import SimilarityResult
from workers.core.similarity.references import IdentityMap, env_identity_maps
from workers.core.transfer.mapping import SpaceMap
from workers.core.transfer.pairwise import PairResult

CANDIDATES = ("identity_env", "dynamics", "hand_written")
"""The maps that may stand in for the learned one (``SimilarityResult.mapping``): the env-unit
identity (where the sizes match and ``identity_candidate`` is on) and the dynamics-consistent
affine maps (:mod:`workers.core.correspondence`, where the budget's ``dynamics_map`` is on),
and the mappings file's maps between two stock tasks of different bodies
(:mod:`workers.core.correspondence.hand_written`, where ``hand_written_maps`` is on).

The normalised ``identity`` competed too at first (``bd8a71a``); it was dropped because it can
win Eq. 5.12 and carry no skill: on Fig. 5.6's HalfCheetah twin (a 200,000-step source at
5,018) it took every seed and its transferred policy beat the trivial policies on none
(``docs/results.md``), whereas the env-unit identity *is* the source policy. A result recorded
with it still acts through it (:func:`transfer_maps`)."""
IDENTITY_PREFERENCE = 1.25
"""Where dynamics errors decide, the env-unit identity wins unless another map's ratio is
below the identity's by more than this factor: an exact identity lets a warm start copy the
source actor's weights, and a fitted map of a true twin only approaches it."""


def map_by_dynamics(similarity: SimilarityResult, allowed: Collection[str]) -> str:
    """The candidate whose transitions agree best with the source's model (lowest ratio).

    Collapsed maps (``None``) never win; where every map collapsed, the learned one stays.
    A hand-written map, where the pair has one, wins unless the env-unit identity does: a
    model of one body cannot judge a map onto another (on Walker2d, over 5 seeds, Hopper's
    model preferred the dynamics fit, 0.75–0.85 against 1.26–1.57, which carried nothing
    while the hand-written map carried 0.19–0.23 of Hopper's skill), and the judge's episodes decide
    whether it acts better than the target's own policy.
    """
    errors = {
        name: error
        for name, error in similarity.dynamics_errors.items()
        if error is not None
        and (name == "reba" or (name in allowed and name in similarity.reference_scores))
    }
    if not errors:
        return "reba"
    best = min(errors, key=lambda name: errors[name])
    identity = errors.get("identity_env")
    if identity is not None and identity <= IDENTITY_PREFERENCE * errors[best]:
        return "identity_env"
    if "hand_written" in errors:
        return "hand_written"
    return best


def map_by_score(similarity: SimilarityResult, allowed: Collection[str]) -> str:
    """The candidate with the best Eq. 5.12 score (the learned map keeps ties)."""
    scored = {
        n: similarity.reference_scores[n]
        for n in CANDIDATES
        if n in allowed and n in similarity.reference_scores
    }
    if not scored:
        return "reba"
    name = max(scored, key=lambda n: scored[n])
    return name if scored[name] > similarity.score else "reba"


def best_map(
    similarity: SimilarityResult, allowed: Collection[str] = ("identity_env",)
) -> SimilarityResult:
    """``similarity`` scored through its winning map, among the learned one and ``allowed``.

    Where the pair has dynamics errors, the map whose transitions agree best with the
    source's model wins (:func:`map_by_dynamics`); else the best Eq. 5.12 score
    (:func:`map_by_score`). The candidates' scores are their references, so nothing is
    recomputed; a result without candidates is returned as it is, and so is one already
    decided.
    """
    if similarity.mapping != "reba":
        return similarity
    if similarity.dynamics_errors:
        name = map_by_dynamics(similarity, allowed)
    else:
        name = map_by_score(similarity, allowed)
    if name == "reba":
        return similarity
    score = similarity.reference_scores[name]
    return replace(
        similarity,
        score=score,
        mean_reward_gap=1.0 - score,
        mapping=name,
        learned_score=similarity.score,
    )


def prefer_best_map(pair: PairResult, allowed: Collection[str] = ("identity_env",)) -> PairResult:
    """``pair`` scored (and acting) with its winning map."""
    return replace(pair, similarity=best_map(pair.similarity, allowed))


def prefer_best_maps(
    rows: list[dict[str, PairResult]], allowed: Collection[str] = ("identity_env",)
) -> list[dict[str, PairResult]]:
    """:func:`prefer_best_map` on every pair of per-seed rows (entry id → pair)."""
    return [
        {entry_id: prefer_best_map(pair, allowed) for entry_id, pair in row.items()} for row in rows
    ]


def transfer_maps(
    pair: PairResult, source: DatasetBounds, target: DatasetBounds
) -> tuple[SpaceMap, SpaceMap]:
    """The (states, actions) maps Algorithm 2 acts through: the ones ``pair`` was scored with.

    ``"identity"`` (the normalised identity, a candidate of ``bd8a71a``'s rule) is still
    understood, so a result recorded with it acts as it was scored.
    """
    mapping = pair.similarity.mapping
    if mapping == "identity":
        return IdentityMap(), IdentityMap()
    if mapping == "identity_env":
        env_identity = env_identity_maps(source, target)
        if env_identity is None:
            raise ValueError("an identity_env result between spaces of other sizes")
        return env_identity
    if mapping == "dynamics":
        if pair.alignment.dynamics is None:
            raise ValueError("a result scored through dynamics maps that its alignment lacks")
        return pair.alignment.dynamics.states, pair.alignment.dynamics.actions
    if mapping == "hand_written":
        if pair.alignment.hand_written is None:
            raise ValueError("a result scored through hand-written maps its alignment lacks")
        return pair.alignment.hand_written
    if mapping != "reba":
        raise ValueError(f"unknown mapping {mapping!r}; use reba or one of {', '.join(CANDIDATES)}")
    return pair.alignment.states, pair.alignment.actions
