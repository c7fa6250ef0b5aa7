"""The identity as a candidate map beside ReBA's, where the spaces match.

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

Eq. 5.12 stays the only judge: where the spaces only happen to have the same sizes (Walker2d
and HalfCheetah: 17 state and 6 action variables each), the identity competes like any map.
"""

from __future__ import annotations

from dataclasses import replace

from workers.core.dataset import DatasetBounds
from workers.core.similarity.dynamics import SimilarityResult
from workers.core.similarity.references import IdentityMap, env_identity_maps
from workers.core.transfer.mapping import SpaceMap
from workers.core.transfer.pairwise import PairResult

CANDIDATES = ("identity_env",)
"""The reference maps that may stand in for the learned one (``SimilarityResult.mapping``).

The normalised ``identity`` competed too at first (``bd8a71a``); it was dropped because it can
win Eq. 5.12 and carry no skill: on Fig. 5.6's HalfCheetah twin (a 200,000-step source at
5,018) it took every seed and its transferred policy beat the trivial policies on none
(``docs/results.md``), whereas the env-unit identity *is* the source policy. A result recorded
with it still acts through it (:func:`transfer_maps`)."""


def best_map(similarity: SimilarityResult) -> SimilarityResult:
    """``similarity`` with the best-scoring candidate map's score (the learned map keeps ties).

    The candidates' scores are their references, so nothing is recomputed; a result without
    them (spaces of other sizes) is returned as it is, and so is one already decided.
    """
    if similarity.mapping != "reba":
        return similarity
    scored = {
        n: similarity.reference_scores[n] for n in CANDIDATES if n in similarity.reference_scores
    }
    if not scored:
        return similarity
    name = max(scored, key=lambda n: scored[n])
    if scored[name] <= similarity.score:
        return similarity
    return replace(
        similarity,
        score=scored[name],
        mean_reward_gap=1.0 - scored[name],
        mapping=name,
        learned_score=similarity.score,
    )


def prefer_best_map(pair: PairResult) -> PairResult:
    """``pair`` scored (and acting) with its best-scoring map."""
    return replace(pair, similarity=best_map(pair.similarity))


def prefer_best_maps(rows: list[dict[str, PairResult]]) -> list[dict[str, PairResult]]:
    """:func:`prefer_best_map` on every pair of per-seed rows (entry id → pair)."""
    return [{entry_id: prefer_best_map(pair) for entry_id, pair in row.items()} for row in rows]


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
    if mapping != "reba":
        raise ValueError(f"unknown mapping {mapping!r}; use reba or one of {', '.join(CANDIDATES)}")
    return pair.alignment.states, pair.alignment.actions
