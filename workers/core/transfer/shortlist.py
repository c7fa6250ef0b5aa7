"""Screening a large knowledge base: the ``k`` entries worth aligning with a target.

ReBA (two alignments per (target seed, entry)) is what makes a step's similarity phase cost
grow with the knowledge base. Before it runs, every entry gets a screening score, and only
the ``k`` best are aligned and scored in full (every entry when there are no more than ``k``).

The screening score is Eq. 5.12 itself after a **short** ReBA: the step's own ReBA settings,
stopped after about ``SCREENING_UPDATES`` updates per space instead of the budget's thousands,
on at most ``SCREENING_SOURCE_ROWS`` of the entry's transitions (its reward-stratified
subsample, :mod:`workers.core.knowledge.subsample`). It is the same quantity as the full
score, estimated early, so it ranks entries as the full score does; a score that needs no
alignment cannot. Measured (``docs/simknot-core.md``): on a Hopper target against Hopper and
HalfCheetah entries, Eq. 5.12's collapse reference and the reward distributions' Wasserstein
distance both ranked the three Hopper entries (the full scan's top 3) below five HalfCheetah
ones, while 100 updates ranked them top 3 in the full scan's order, at ~1/20 of an
alignment's cost.

Entries are ranked by the screening score averaged over the target seeds, so every seed aligns
the same shortlist (the seeds of one step share its entries and its fan-out).

With the budget's ``identity_candidate``, an entry whose spaces have the target's sizes is
screened by the better of the short ReBA's score and the identity's (exact, as it needs no
alignment: :mod:`workers.core.transfer.candidates`), so the full scan's choice of the identity
is not lost to a short alignment's underestimate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from workers.core.knowledge.base import KnowledgeEntry
from workers.core.knowledge.prepared import PreparedData
from workers.core.knowledge.subsample import reward_stratified_rows
from workers.core.models.regression import Regressors
from workers.core.reba.config import ReBAConfig
from workers.core.similarity.dynamics import dynamics_similarity
from workers.core.similarity.references import data_identity_maps
from workers.core.stopping import StopCheck
from workers.core.transfer.pairwise import PairInputs, align

SCREENING_UPDATES = 100
"""ReBA updates per space (at least) of a screening alignment."""

SCREENING_SOURCE_ROWS = 10_000
"""An entry's transitions a screening alignment reads at most."""


@dataclass(frozen=True)
class Screening:
    """Every entry's screening score and the entries kept for the full alignment.

    Attributes:
        k: Entries kept at most.
        scores: Entry id → Eq. 5.12 after a short ReBA, mean over target seeds.
        kept: The ids aligned and scored in full, most promising first.
    """

    k: int
    scores: dict[str, float]
    kept: list[str]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {"k": self.k, "scores": self.scores, "kept": self.kept}


def screening_config(reba: ReBAConfig) -> ReBAConfig:
    """``reba`` stopped early: one epoch, or as many as ``SCREENING_UPDATES`` updates take."""
    return replace(reba, epochs=1, min_updates=SCREENING_UPDATES)


def screening_source(source: PreparedData) -> PreparedData:
    """At most ``SCREENING_SOURCE_ROWS`` of ``source``, chosen by reward rank."""
    if len(source) <= SCREENING_SOURCE_ROWS:
        return source
    rows = reward_stratified_rows(source.rewards, SCREENING_SOURCE_ROWS)
    return replace(
        source,
        obs=source.obs[rows],
        actions=source.actions[rows],
        rewards=source.rewards[rows],
        next_obs=source.next_obs[rows],
        state_neighbours=None,  # they index the whole dataset's rows
        action_neighbours=None,
    )


def screening_score(pair: PairInputs, reba: ReBAConfig, identity_candidate: bool = False) -> float:
    """Eq. 5.12 of the pair's target against its source after a short ReBA.

    With ``identity_candidate``, the better of that and the env-unit identity's Eq. 5.12 where
    the spaces have the same sizes (the score a full pair gets as its ``identity_env``
    reference).

    Raises:
        StoppedError: ``should_stop`` said so, aligning or scoring.
    """
    source, source_models, target, target_models, n_actions, seed, should_stop = pair
    config = screening_config(reba)
    if config.needs_neighbours:  # the seed-literal geometry reads Eq. 5.11's neighbours
        config = replace(config, geometry="all_pairs")
    aligned = align(screening_source(source), target, config, seed, should_stop=should_stop)
    maps: list[tuple[Any, Any]] = [(aligned.states, aligned.actions)]
    env_identity = data_identity_maps(source, target)
    if identity_candidate and env_identity is not None:
        maps.append(env_identity)
    return max(
        dynamics_similarity(
            target, states, actions, source_models, target_models, n_actions, seed, should_stop
        ).score
        for states, actions in maps
    )


def screen(
    entries: Sequence[KnowledgeEntry],
    targets: Sequence[PreparedData],
    target_models: Sequence[Regressors],
    seeds: Sequence[int],
    k: int,
    reba: ReBAConfig,
    n_actions: int,
    least_similar: bool = False,
    should_stop: StopCheck | None = None,
    on_progress: Callable[[int, int], None] | None = None,
    identity_candidate: bool = False,
) -> Screening:
    """Score every entry against every target seed and keep the ``k`` best on average.

    ``least_similar`` keeps the ``k`` lowest instead (``simknot-lss`` transfers from the
    least similar entry, so its shortlist is the other end of the ranking). ``on_progress``
    is told (entries screened, entries in all) after each; ``identity_candidate`` is
    :func:`screening_score`'s.

    Raises:
        StoppedError: ``should_stop`` said so while scoring.
    """
    scores: dict[str, float] = {}
    for entry in entries:
        source, models = entry.prepared(neighbours=False), entry.source_models()  # unread
        per_seed = [
            screening_score(
                PairInputs(source, models, target, target_model, n_actions, seed, should_stop),
                reba,
                identity_candidate,
            )
            for target, target_model, seed in zip(targets, target_models, seeds, strict=True)
        ]
        scores[entry.id] = sum(per_seed) / len(per_seed)
        if on_progress is not None:
            on_progress(len(scores), len(entries))
    sign = 1.0 if least_similar else -1.0
    kept = sorted(scores, key=lambda entry_id: sign * scores[entry_id])[:k]
    return Screening(k, scores, kept)
