"""A guard against negative transfer (beyond the seed: its own future work, Fig. 6.2).

The seed's agent always transfers from the most similar entry, even when no entry is similar
at all (Swimmer → IDP and HalfCheetah → IDP hurt). The guard asks, from the data available
before the transfer period, whether the best entry carries more reward structure than *no*
source: each seed's target data is copied with its rewards permuted across transitions (which
keeps the reward distribution and destroys its relation to states and actions), scored with
Eq. 5.12 exactly like an entry, and the guard fires, so the task is learned from scratch,
when the best entry's score (mean over seeds) does not beat that null score.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from workers.core.dataset import Dataset
from workers.core.knowledge.base import train_source_models
from workers.core.knowledge.prepared import PreparedData, prepare
from workers.core.models.regression import ModelConfig, Regressors
from workers.core.reba.config import ReBAConfig
from workers.core.seeding import Stream, derive_seed
from workers.core.stopping import StopCheck
from workers.core.transfer.pairwise import PairInputs, PairResult, align_and_score

GUARD_KEY = 7_777_777


@dataclass(frozen=True)
class GuardDecision:
    """What the guard saw and decided."""

    fired: bool
    """True: no entry beat the null score; the task is learned from scratch."""
    best_score: float
    """The best entry's Eq. 5.12 score, mean over seeds."""
    null_score: float
    """The score of the target's own data with permuted rewards, mean over seeds."""
    best_entry: str | None


def null_score(
    dataset: Dataset,
    target: PreparedData,
    target_models: Regressors,
    reba: ReBAConfig,
    models: ModelConfig,
    n_actions: int,
    seed: int,
    should_stop: StopCheck | None = None,
) -> float:
    """Eq. 5.12 of the target against a copy of its data whose rewards are permuted.

    Raises:
        StoppedError: ``should_stop`` said so (indexing, fitting, aligning or scoring).
    """
    rng = np.random.default_rng(derive_seed(seed, Stream.EVALUATION, GUARD_KEY))
    shuffled = replace(dataset, rewards=dataset.rewards[rng.permutation(len(dataset.rewards))])
    source = prepare(shuffled, reba.k, index=reba.needs_neighbours, should_stop=should_stop)
    source_models = train_source_models(source, models, seed, should_stop)
    inputs = PairInputs(source, source_models, target, target_models, n_actions, seed, should_stop)
    pair = align_and_score("null", inputs, reba)
    return float(pair.similarity.score)


def decide(rows: Sequence[dict[str, PairResult]], nulls: Sequence[float]) -> GuardDecision:
    """Fire when the best entry (by mean score over seeds) does not beat the null score."""
    means: dict[str, float] = {}
    for entry_id in rows[0] if rows else {}:
        means[entry_id] = float(np.mean([row[entry_id].similarity.score for row in rows]))
    best = max(means, key=lambda e: means[e]) if means else None
    best_score = means[best] if best is not None else float("-inf")
    null = float(np.mean(nulls)) if nulls else float("inf")
    return GuardDecision(best_score <= null, best_score, null, best)
