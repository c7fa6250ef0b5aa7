"""What one target seed transfers: an entry's policy through one pair of maps.

Eq. 5.12 scores every (entry, map) pair a seed aligned: the learned ReBA map, and, where the
spaces have the target's sizes and the budget's ``identity_candidate`` is on, the env-unit
identity (:mod:`workers.core.transfer.candidates`). Each such pair is a *candidate*; the
judge (:mod:`workers.core.transfer.judge`) lets the best-scoring ones act, and the one it
keeps, if any, is the seed's :class:`TransferPlan`, which a transfer mode
(:mod:`workers.core.transfer.modes`) puts into the target's learner.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from workers.core.dataset import DatasetBounds
from workers.core.knowledge.base import KnowledgeEntry
from workers.core.sac.policy import GaussianPolicy
from workers.core.sac.source_agent import SourceAgent
from workers.core.similarity.references import env_identity_maps
from workers.core.transfer.candidates import CANDIDATES, transfer_maps
from workers.core.transfer.mapping import SpaceMap, TransferredPolicy
from workers.core.transfer.pairwise import PairResult


@dataclass
class TransferPlan:
    """One candidate (entry, map) of one target seed, ready to act or to warm-start from."""

    entry: KnowledgeEntry
    mapping: str
    """``"reba"`` (the learned alignment), ``"identity_env"`` (the same point in env units) or
    ``"dynamics"`` (the dynamics-consistent affine maps)."""
    score: float
    """Eq. 5.12 of this map."""
    states: SpaceMap
    actions: SpaceMap
    source_bounds: DatasetBounds
    target_bounds: DatasetBounds

    @cached_property
    def guide(self) -> TransferredPolicy:
        """The source policy acting on the target through the maps (Algorithm 2)."""
        return TransferredPolicy(
            self.entry.policy(), self.states, self.actions, self.source_bounds,
            self.target_bounds,
        )  # fmt: skip

    @property
    def exact_identity(self) -> bool:
        """Whether the guide *is* the source policy on the target's own units.

        The env-unit identity between spaces of the same sizes whose action boxes are equal:
        the source actor's weights then act on the target exactly as the guide does.
        """
        if self.mapping != "identity_env":
            return False
        source, target = self.source_bounds.actions, self.target_bounds.actions
        return bool(
            source.low.shape == target.low.shape
            and np.array_equal(source.low, target.low)
            and np.array_equal(source.high, target.high)
        )

    def source_actor(self) -> GaussianPolicy | None:
        """The source's SAC actor (``None``: the entry's policy is another learner's)."""
        policy = self.entry.policy()
        return policy if isinstance(policy, GaussianPolicy) else None

    def source_agent(self) -> SourceAgent | None:
        """The source's Q critics and temperature (``None``: consolidated without them)."""
        return self.entry.q_critics()

    def describe(self) -> dict[str, object]:
        """JSON: which entry, which map, its score."""
        return {"entry_id": self.entry.id, "mapping": self.mapping, "score": self.score}


def chosen_plan(
    entry: KnowledgeEntry, pair: PairResult, target_bounds: DatasetBounds
) -> TransferPlan:
    """The plan Algorithm 1 as written acts through: the map ``pair`` was scored with."""
    source_bounds = entry.bounds()
    states, actions = transfer_maps(pair, source_bounds, target_bounds)
    return TransferPlan(
        entry, pair.similarity.mapping, pair.similarity.score, states, actions, source_bounds,
        target_bounds,
    )  # fmt: skip


def candidates(
    row: Mapping[str, PairResult],
    entries: Mapping[str, KnowledgeEntry],
    target_bounds: DatasetBounds,
    allowed_maps: Collection[str],
    method: str,
) -> list[TransferPlan]:
    """Every (entry, map) candidate of one seed's row: each entry's winning map first.

    Each entry's candidates are its learned map and those of ``allowed_maps`` it has
    (:data:`~workers.core.transfer.candidates.CANDIDATES`). The map each pair was scored
    through (its winner: :func:`~workers.core.transfer.candidates.best_map`) comes first, the
    winners ordered by their Eq. 5.12 score, then the other maps by theirs: so a judge of the
    first ``k`` tries the best entries through their best maps. ``simknot-lss`` ranks the least
    similar first (its control). Ties keep the learned map first, then the entries' order.
    """
    found: list[tuple[bool, TransferPlan]] = []
    for entry_id, pair in row.items():
        entry, similarity = entries[entry_id], pair.similarity
        source_bounds = entry.bounds()
        learned = similarity.score if similarity.learned_score is None else similarity.learned_score
        found.append((similarity.mapping == "reba", TransferPlan(
            entry, "reba", float(learned), pair.alignment.states, pair.alignment.actions,
            source_bounds, target_bounds,
        )))  # fmt: skip
        for name in CANDIDATES:
            score = similarity.reference_scores.get(name)
            if name not in allowed_maps or score is None:
                continue
            maps = _candidate_maps(name, pair, source_bounds, target_bounds)
            if maps is None:
                continue
            plan = TransferPlan(entry, name, float(score), *maps, source_bounds, target_bounds)
            found.append((similarity.mapping == name, plan))
    sign = -1.0 if method == "simknot-lss" else 1.0
    ranked = sorted(found, key=lambda item: (not item[0], -sign * item[1].score))
    return [plan for _, plan in ranked]


def _candidate_maps(
    name: str, pair: PairResult, source: DatasetBounds, target: DatasetBounds
) -> tuple[SpaceMap, SpaceMap] | None:
    """The (states, actions) maps of candidate ``name`` (``None``: this pair has none)."""
    if name == "dynamics":
        fitted = pair.alignment.dynamics
        return None if fitted is None else (fitted.states, fitted.actions)
    if name == "hand_written":
        return pair.alignment.hand_written
    return env_identity_maps(source, target)
