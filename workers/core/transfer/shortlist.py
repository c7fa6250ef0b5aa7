"""Screening a large knowledge base: the ``k`` entries worth aligning with a target.

ReBA (two alignments per (target seed, entry)) is what makes a step's similarity phase
cost grow with the knowledge base. Before it runs, every entry gets a screening score that
needs no alignment, and only the ``k`` best are aligned and scored with Eq. 5.12 (every
entry when there are no more than ``k``).

The screening score is Eq. 5.12's own ``collapse`` reference
(:mod:`workers.core.similarity.references`): every target state and action mapped to the
entry's mean normalised state and action, scored with the same reward models
(``R̂_X`` of the entry, ``R̂_Y`` of the target). It asks how well the entry's reward model can
explain the target's rewards at all, which is the part of Eq. 5.12 an alignment cannot
change: an alignment moves the source's points, but the score is bounded by how close the
two reward distributions are. It costs one model evaluation over the target rows per entry
and needs only the entry's stored models and mean point (``entry.json``), not its dataset.
Measured on the Fig. 5.6 matrix at ``cpu`` (``docs/simknot-core.md``): the full scan's top
source is within the screening's top 3 for 6 of 6 targets.

Entries are ranked by the screening score averaged over the target seeds, so every seed
aligns the same shortlist (the seeds of one step share its entries and its fan-out).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from workers.core.knowledge.base import KnowledgeEntry
from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import Regressors
from workers.core.similarity.dynamics import dynamics_similarity
from workers.core.similarity.references import ConstantMap
from workers.core.stopping import StopCheck


@dataclass(frozen=True)
class Screening:
    """Every entry's screening score and the entries kept for ReBA.

    Attributes:
        k: Entries kept at most.
        scores: Entry id → the collapse reference of Eq. 5.12, mean over target seeds.
        kept: The ids aligned and scored, most promising first.
    """

    k: int
    scores: dict[str, float]
    kept: list[str]

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {"k": self.k, "scores": self.scores, "kept": self.kept}


def screening_score(
    entry: KnowledgeEntry,
    source_models: Regressors,
    target: PreparedData,
    target_models: Regressors,
    n_actions: int,
    seed: int,
    should_stop: StopCheck | None = None,
) -> float:
    """Eq. 5.12 with every target point mapped to the entry's mean state and action."""
    mean_obs, mean_action = entry.mean_point()
    return dynamics_similarity(
        target,
        ConstantMap(mean_obs),
        ConstantMap(mean_action),
        source_models,
        target_models,
        n_actions,
        seed,
        should_stop,
    ).score


def screen(
    entries: Sequence[KnowledgeEntry],
    targets: Sequence[PreparedData],
    target_models: Sequence[Regressors],
    seeds: Sequence[int],
    k: int,
    n_actions: int,
    least_similar: bool = False,
    should_stop: StopCheck | None = None,
) -> Screening:
    """Score every entry against every target seed and keep the ``k`` best on average.

    ``least_similar`` keeps the ``k`` lowest instead (``simknot-lss`` transfers from the
    least similar entry, so its shortlist is the other end of the ranking).

    Raises:
        StoppedError: ``should_stop`` said so while scoring.
    """
    scores: dict[str, float] = {}
    for entry in entries:
        models = entry.source_models()
        per_seed = [
            screening_score(entry, models, target, target_model, n_actions, seed, should_stop)
            for target, target_model, seed in zip(targets, target_models, seeds, strict=True)
        ]
        scores[entry.id] = sum(per_seed) / len(per_seed)
    sign = 1.0 if least_similar else -1.0
    kept = sorted(scores, key=lambda entry_id: sign * scores[entry_id])[:k]
    return Screening(k, scores, kept)
