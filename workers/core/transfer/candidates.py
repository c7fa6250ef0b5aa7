"""The identities as candidate maps beside ReBA's, where the spaces match.

Algorithm 1 acts through the learned alignment of the most similar source. Between two tasks
whose state spaces and action spaces have the same sizes, two identities are maps too, and
Eq. 5.12 already scores both with the same models and data as references
(:mod:`workers.core.similarity.references`): ``identity`` (every normalised variable to itself,
the target's data range stretched onto the source's) and ``identity_env`` (the same point in
the environment's units). With the budget's ``identity_candidate`` (on by default, off for the
seed-literal variant), a pair's similarity is the best of the three maps' scores, and
Algorithm 2 acts through the map that won. The seed is silent (its maps are always learned);
the measurements that decided it are in ``docs/simknot-core.md``: between two runs of one task
ReBA's map carries none of the source's skill (a HalfCheetah source that runs at 1,187 acts at
−256 through it), both identities carry most or all of it, and Eq. 5.12 ranks the
normalised identity above the learned map on every locomotion twin measured.

Eq. 5.12 stays the only judge: where the spaces only happen to have the same sizes (Walker2d
and HalfCheetah: 17 state and 6 action variables each), the identities compete like any map.
"""

from __future__ import annotations

from dataclasses import replace

from workers.core.dataset import DatasetBounds
from workers.core.similarity.dynamics import SimilarityResult
from workers.core.similarity.references import EnvIdentityMap, IdentityMap
from workers.core.transfer.mapping import SpaceMap
from workers.core.transfer.pairwise import PairResult

CANDIDATES = ("identity", "identity_env")
"""The reference maps that may stand in for the learned one (``SimilarityResult.mapping``)."""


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
    """The (states, actions) maps Algorithm 2 acts through: the ones ``pair`` was scored with."""
    mapping = pair.similarity.mapping
    if mapping == "identity":
        return IdentityMap(), IdentityMap()
    if mapping == "identity_env":
        return EnvIdentityMap(source.obs, target.obs), EnvIdentityMap(
            source.actions, target.actions
        )
    if mapping != "reba":
        raise ValueError(f"unknown mapping {mapping!r}; use reba or one of {', '.join(CANDIDATES)}")
    return pair.alignment.states, pair.alignment.actions
