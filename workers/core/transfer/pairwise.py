"""Align a target with one knowledge-base entry and measure their similarity.

This is Algorithm 1's inner loop body (lines 8-9) for one source: independent of every other
entry, so the workers can run one job per entry in parallel.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from workers.core.correspondence.affine import AffineMap
from workers.core.correspondence.dynamics_error import dynamics_error
from workers.core.correspondence.fit import DynamicsMap, DynamicsMapConfig, fit_dynamics_map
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
from workers.core.similarity.references import env_identity_maps, reference_scores
from workers.core.stopping import StopCheck, StoppedError

HAND_WRITTEN_FILES = ("hand_written_states", "hand_written_actions")


def _load_hand_written(directory: str | Path) -> tuple[AffineMap, AffineMap] | None:
    if not all((Path(directory) / f"{name}.json").exists() for name in HAND_WRITTEN_FILES):
        return None
    states, actions = (AffineMap.load(directory, name) for name in HAND_WRITTEN_FILES)
    return states, actions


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
    dynamics: DynamicsMap | None = None
    """The dynamics-consistent affine maps beside ReBA's (``None``: the budget fits none)."""
    hand_written: tuple[AffineMap, AffineMap] | None = None
    """The mappings file's (states, actions) maps of the two tasks
    (:mod:`workers.core.correspondence.hand_written`; ``None``: it has none for them)."""

    def save(self, directory: str | Path) -> Path:
        """Write ``states.{pt,json}``, ``actions.{pt,json}`` and the other maps it has."""
        self.states.save(directory, "states")
        self.actions.save(directory, "actions")
        if self.dynamics is not None:
            self.dynamics.save(directory)
        if self.hand_written is not None:
            for maps, name in zip(self.hand_written, HAND_WRITTEN_FILES, strict=True):
                maps.save(directory, name)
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
            dynamics=DynamicsMap.load(directory) if DynamicsMap.exists(directory) else None,
            hand_written=_load_hand_written(directory),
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
            "dynamics_map": None if self.dynamics is None else self.dynamics.summary(),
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


Space = Literal["states", "actions"]
SPACES: tuple[Space, ...] = ("states", "actions")
"""The two alignments of a pair, in the order :func:`align` trains them."""


def _side(data: PreparedData, space: Space) -> AlignmentSide:
    """One dataset's points, rewards and neighbours in ``space``."""
    if space == "states":
        return AlignmentSide(data.obs, data.rewards, data.state_neighbours)
    return AlignmentSide(data.actions, data.rewards, data.action_neighbours)


def align_space(
    source: PreparedData,
    target: PreparedData,
    pairs: tuple[NDArray[np.int64], NDArray[np.int64]],
    space: Space,
    config: ReBAConfig,
    seed: int = 0,
    on_epoch: Callable[[int, dict[str, float]], None] | None = None,
    should_stop: StopCheck | None = None,
) -> tuple[SpaceAlignment, AlignmentHistory]:
    """ReBA in one space (X = source, Y = target) on the reward ``pairs`` of Eq. 5.10.

    The two spaces' trainings share nothing but the pairs (each seeds its own networks and
    batch order with ``seed``), so they can run in different processes and give what
    :func:`align` gives.

    Raises:
        StoppedError: ``should_stop`` said so.
    """
    alignment, history = train_alignment(
        _side(source, space), _side(target, space), pairs, config, seed, on_epoch, should_stop
    )
    if history.stopped:
        raise StoppedError(f"aligning the {space} was stopped")
    return alignment, history


def pair_alignment(
    states: tuple[SpaceAlignment, AlignmentHistory],
    actions: tuple[SpaceAlignment, AlignmentHistory],
    target: PreparedData,
    seconds: float,
) -> PairAlignment:
    """Both spaces' alignments as one pair, with its diagnostics measured on ``target``."""
    started = time.perf_counter()
    diagnostics = alignment_diagnostics(states[0], actions[0], target)
    return PairAlignment(
        states[0], actions[0], states[1], actions[1],
        seconds + time.perf_counter() - started, diagnostics,
    )  # fmt: skip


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
    halves = []
    for space in SPACES:
        report = None if on_epoch is None else partial(on_epoch, space)
        halves.append(align_space(source, target, pairs, space, config, seed, report, should_stop))
    return pair_alignment(halves[0], halves[1], target, time.perf_counter() - started)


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


class PairInputs(NamedTuple):
    """What one (source, target) pair is aligned and scored from: both sides and the draw.

    Every function that aligns or scores one pair takes these together (Algorithm 1, lines
    8-9, for one source); ``n_actions`` and ``seed`` are Eq. 5.12's ``|A_y|`` and its seed.
    """

    source: PreparedData
    """The source entry's normalised data ``D_X`` (with neighbours where ReBA needs them)."""
    source_models: Regressors
    """``R̂_X`` and ``Φ̂_X``, the source's reward and transition models."""
    target: PreparedData
    """The target's normalised data ``D_Y``."""
    target_models: Regressors
    """``R̂_Y``, the target's reward model."""
    n_actions: int = 10
    """``|A_y|``: actions drawn per target state in Eq. 5.12."""
    seed: int = 0
    """Seeds the alignment, the fit and the draw of ``A_y``."""
    should_stop: StopCheck | None = None
    """Cooperative cancel, checked inside every phase."""


def align_and_score(
    entry_id: str,
    pair: PairInputs,
    config: ReBAConfig,
    dynamics: DynamicsMapConfig | None = None,
    hand_written: tuple[AffineMap, AffineMap] | None = None,
) -> PairResult:
    """Align the target with one source and score them with Eq. 5.12, beside its references.

    Raises:
        StoppedError: ``should_stop`` said so, aligning or scoring.
    """
    alignment = align(pair.source, pair.target, config, pair.seed, should_stop=pair.should_stop)
    return score_pair(entry_id, alignment, pair, dynamics, hand_written)


def score_pair(
    entry_id: str,
    alignment: PairAlignment,
    pair: PairInputs,
    dynamics: DynamicsMapConfig | None = None,
    hand_written: tuple[AffineMap, AffineMap] | None = None,
) -> PairResult:
    """Eq. 5.12 of an aligned pair, beside its reference scores (the end of a pair's work).

    With ``dynamics``, the dynamics-consistent maps are fitted too (once: an alignment that
    has them keeps them), scored with Eq. 5.12 as the ``"dynamics"`` candidate, and every
    candidate's dynamics error is recorded (:func:`candidate_dynamics_errors`). With
    ``hand_written`` maps (:func:`~workers.core.correspondence.hand_written.hand_written_maps`),
    the alignment keeps them and they are scored as the ``"hand_written"`` candidate.

    Raises:
        StoppedError: ``should_stop`` said so.
    """
    source, source_models, target, target_models, n_actions, seed, should_stop = pair
    eq_5_12 = partial(
        dynamics_similarity, target, source_models=source_models, target_models=target_models,
        n_actions=n_actions, seed=seed, should_stop=should_stop,
    )  # fmt: skip
    score = eq_5_12(alignment.states, alignment.actions)
    references = reference_scores(
        source, target, source_models, target_models, n_actions, seed, should_stop
    )
    if hand_written is not None and alignment.hand_written is None:
        alignment = replace(alignment, hand_written=hand_written)
    if alignment.hand_written is not None:
        references["hand_written"] = eq_5_12(*alignment.hand_written).score
    errors: dict[str, float | None] = {}
    if dynamics is not None:
        if alignment.dynamics is None:
            fitted = fit_dynamics_map(source, source_models, target, dynamics, seed, should_stop)
            alignment = replace(alignment, dynamics=fitted)
        assert alignment.dynamics is not None
        references["dynamics"] = eq_5_12(
            alignment.dynamics.states, alignment.dynamics.actions
        ).score
        errors = candidate_dynamics_errors(alignment, source, target, source_models)
    similarity = replace(score, reference_scores=references, dynamics_errors=errors)
    return PairResult(entry_id, similarity, alignment)


def candidate_dynamics_errors(
    alignment: PairAlignment, source: PreparedData, target: PreparedData, models: Regressors
) -> dict[str, float | None]:
    """The dynamics error ratio of each candidate map (``None``: collapsed)."""
    maps: dict[str, tuple[Any, Any]] = {"reba": (alignment.states, alignment.actions)}
    identity = env_identity_maps(source.bounds, target.bounds)
    if identity is not None:
        maps["identity_env"] = identity
    if alignment.dynamics is not None:
        maps["dynamics"] = (alignment.dynamics.states, alignment.dynamics.actions)
    if alignment.hand_written is not None:
        maps["hand_written"] = alignment.hand_written
    errors: dict[str, float | None] = {}
    for name, (states, actions) in maps.items():
        error = dynamics_error(target, states, actions, models)
        errors[name] = None if error.collapsed else error.ratio
    return errors
