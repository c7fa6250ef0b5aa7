"""Align a target with one knowledge-base entry and measure their similarity.

This is Algorithm 1's inner loop body (lines 8-9) for one source: independent of every other
entry, so the workers can run one job per entry in parallel.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import ModelConfig, Regressors, train_models
from workers.core.nn.device import describe_device
from workers.core.reba.alignment import (
    AlignmentHistory,
    AlignmentSide,
    SpaceAlignment,
    train_alignment,
)
from workers.core.reba.config import ReBAConfig
from workers.core.reba.diagnostics import mapping_diagnostics
from workers.core.reba.pairing import pair_by_nearest_reward
from workers.core.similarity.dynamics import SimilarityResult, dynamics_similarity
from workers.core.similarity.references import reference_scores
from workers.core.stopping import StopCheck, StoppedError


@dataclass
class PairAlignment:
    """A source-target alignment of states and actions, with its training histories."""

    states: SpaceAlignment
    actions: SpaceAlignment
    state_history: AlignmentHistory
    action_history: AlignmentHistory
    seconds: float
    diagnostics: dict[str, Any] = field(default_factory=dict)
    """How much the mappings keep: ``{"states": {...}, "actions": {...}, "collapsed": bool}``
    (:mod:`workers.core.reba.diagnostics`)."""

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
            "device": describe_device(self.states.device),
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


def alignment_diagnostics(
    states: SpaceAlignment, actions: SpaceAlignment, target: PreparedData
) -> dict[str, Any]:
    """Both spaces' diagnostics and whether either collapsed (JSON form).

    See :mod:`workers.core.reba.diagnostics`.
    """
    state_diagnostics = mapping_diagnostics(states, target.obs)
    action_diagnostics = mapping_diagnostics(actions, target.actions)
    return {
        "states": state_diagnostics.to_dict(),
        "actions": action_diagnostics.to_dict(),
        "collapsed": state_diagnostics.collapsed or action_diagnostics.collapsed,
    }


def align(
    source: PreparedData,
    target: PreparedData,
    config: ReBAConfig,
    seed: int = 0,
    on_epoch: Callable[[str, int, dict[str, float]], None] | None = None,
    should_stop: StopCheck | None = None,
) -> PairAlignment:
    """ReBA for states and for actions (X = source, Y = target), on the same reward pairs.

    The pairs of Eq. 5.10 depend on the rewards only, which states and actions share
    (§5.1.1), so they are matched once for both alignments.

    Raises:
        StoppedError: ``should_stop`` said so (an unfinished alignment maps nothing: the
            actions are not aligned after stopped states, nor is anything measured).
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

        alignment, history = train_alignment(x, y, pairs, config, seed, report, should_stop)
        if history.stopped:
            raise StoppedError(f"aligning the {space} was stopped")
        alignments.append((alignment, history))
    (states, state_history), (actions, action_history) = alignments
    diagnostics = alignment_diagnostics(states, actions, target)
    return PairAlignment(
        states, actions, state_history, action_history, time.perf_counter() - started, diagnostics
    )


def train_target_models(
    target: PreparedData,
    config: ModelConfig,
    seed: int = 0,
    should_stop: StopCheck | None = None,
    on_epoch: Callable[[int, int], None] | None = None,
) -> Regressors:
    """``R̂_Y``: the target's reward model (``"reward"``) on its normalised data.

    ``on_epoch`` is told (epochs done, most epochs) as :func:`train_models` runs.

    Raises:
        StoppedError: ``should_stop`` said so before the model was fitted.
    """
    models, history = train_models(
        target.state_action(), {"reward": target.rewards}, config, seed, should_stop, on_epoch
    )
    if history.stopped:
        raise StoppedError("fitting the target's reward model was stopped")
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
    should_stop: StopCheck | None = None,
) -> PairResult:
    """Align the target with one source and score them with Eq. 5.12, beside its references.

    Raises:
        StoppedError: ``should_stop`` said so, aligning or scoring.
    """
    alignment = align(source, target, config, seed, should_stop=should_stop)
    score = dynamics_similarity(
        target, alignment.states, alignment.actions, source_models, target_models, n_actions,
        seed, should_stop,
    )  # fmt: skip
    references = reference_scores(
        source, target, source_models, target_models, n_actions, seed, should_stop
    )
    return PairResult(entry_id, replace(score, reference_scores=references), alignment)
