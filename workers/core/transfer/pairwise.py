"""Align a target with one knowledge-base entry and measure their similarity.

This is Algorithm 1's inner loop body (lines 8-9) for one source: independent of every other
entry, so the workers can run one job per entry in parallel.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import ModelConfig, Regressors, train_models
from workers.core.reba.alignment import (
    AlignmentHistory,
    AlignmentSide,
    SpaceAlignment,
    train_alignment,
)
from workers.core.reba.config import ReBAConfig
from workers.core.reba.pairing import pair_by_nearest_reward
from workers.core.similarity.dynamics import SimilarityResult, dynamics_similarity


@dataclass
class PairAlignment:
    """A source-target alignment of states and actions, with its training histories."""

    states: SpaceAlignment
    actions: SpaceAlignment
    state_history: AlignmentHistory
    action_history: AlignmentHistory
    seconds: float
    diagnostics: dict[str, float] = field(default_factory=dict)
    """How much the mappings keep (see :func:`mapping_diagnostics`)."""

    def save(self, directory: str | Path) -> Path:
        """Write ``states.{pt,json}`` and ``actions.{pt,json}``."""
        self.states.save(directory, "states")
        self.actions.save(directory, "actions")
        return Path(directory)

    @classmethod
    def load(cls, directory: str | Path) -> PairAlignment:
        """Read an alignment written by :meth:`save` (without its histories)."""
        return cls(
            SpaceAlignment.load(directory, "states"),
            SpaceAlignment.load(directory, "actions"),
            AlignmentHistory(),
            AlignmentHistory(),
            0.0,
        )

    def summary(self) -> dict[str, Any]:
        """Seconds per epoch and the final loss terms of both alignments."""
        return {
            "seconds": self.seconds,
            "n_pairs": self.state_history.n_pairs,
            "states": {
                "seconds_per_epoch": self.state_history.seconds_per_epoch,
                "final_losses": self.state_history.final(),
            },
            "actions": {
                "seconds_per_epoch": self.action_history.seconds_per_epoch,
                "final_losses": self.action_history.final(),
            },
            "diagnostics": self.diagnostics,
        }


def mapping_diagnostics(
    alignment: SpaceAlignment, source: NDArray[np.float32], target: NDArray[np.float32]
) -> dict[str, float]:
    """Whether an alignment carries information, on the target's own points.

    * ``reconstruction_ratio``: MSE of ``g⁻¹(g(y))`` over the target's variance (1 means
      the decoder outputs the mean: nothing is kept);
    * ``mapped_spread``: std of ``f⁻¹(g(y))`` over the source's std (0 means every target
      point maps to the same source point).
    """
    variance = float(target.var(axis=0).mean()) or 1.0
    spread = float(source.std(axis=0).mean()) or 1.0
    reconstructed = alignment.decode_y(alignment.encode_y(target))
    mapped = alignment.y_to_x(target)
    return {
        "reconstruction_ratio": float(np.square(reconstructed - target).mean()) / variance,
        "mapped_spread": float(mapped.std(axis=0).mean()) / spread,
    }


def align(
    source: PreparedData,
    target: PreparedData,
    config: ReBAConfig,
    seed: int = 0,
    on_epoch: Callable[[str, int, dict[str, float]], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PairAlignment:
    """ReBA for states and for actions (X = source, Y = target), on the same reward pairs.

    The pairs of Eq. 5.10 depend on the rewards only, which states and actions share
    (§5.1.1), so they are matched once for both alignments.
    """
    started = time.perf_counter()
    pairs = pair_by_nearest_reward(source.rewards, target.rewards)
    alignments = []
    for space in ("states", "actions"):
        if space == "states":
            x = AlignmentSide(source.obs, source.rewards, source.state_neighbours)
            y = AlignmentSide(target.obs, target.rewards, target.state_neighbours)
        else:
            x = AlignmentSide(source.actions, source.rewards, source.action_neighbours)
            y = AlignmentSide(target.actions, target.rewards, target.action_neighbours)

        def report(epoch: int, losses: dict[str, float], name: str = space) -> None:
            if on_epoch is not None:
                on_epoch(name, epoch, losses)

        alignments.append(train_alignment(x, y, pairs, config, seed, report, should_stop))
    (states, state_history), (actions, action_history) = alignments
    diagnostics = {
        f"{space}_{key}": value
        for space, alignment, x, y in (
            ("states", states, source.obs, target.obs),
            ("actions", actions, source.actions, target.actions),
        )
        for key, value in mapping_diagnostics(alignment, x, y).items()
    }
    return PairAlignment(
        states, actions, state_history, action_history, time.perf_counter() - started, diagnostics
    )


def train_target_models(target: PreparedData, config: ModelConfig, seed: int = 0) -> Regressors:
    """``R̂_Y``: the target's reward model (``"reward"``) on its normalised data."""
    models, _ = train_models(target.state_action(), {"reward": target.rewards}, config, seed)
    return models


@dataclass
class PairResult:
    """What one (target, entry) job produces."""

    entry_id: str
    similarity: SimilarityResult
    alignment: PairAlignment


def align_and_score(
    entry_id: str,
    source: PreparedData,
    source_models: Regressors,
    target: PreparedData,
    target_models: Regressors,
    config: ReBAConfig,
    n_actions: int = 10,
    seed: int = 0,
    should_stop: Callable[[], bool] | None = None,
) -> PairResult:
    """Align the target with one source and score them with Eq. 5.12."""
    alignment = align(source, target, config, seed, should_stop=should_stop)
    score = dynamics_similarity(
        target, alignment.states, alignment.actions, source_models, target_models, n_actions, seed
    )
    return PairResult(entry_id, score, alignment)
