"""Affine state and action maps that respect the dynamics: match, search, rank.

1. **Like with like.** The target's data is its sampling phase: a fresh learner's first
   steps. The source's entry stores its own run oldest first, so its first ``len(D_Y)``
   transitions are the same kind of data (its own sampling phase); the variable matching and
   each variable's scale and offset are taken against those (:func:`sampling_phase_of`).
   Against the source's whole data (a trained policy's states) the same matching found 13 of
   HalfCheetah's 17 variables, and the right permutation with the moments of all the data
   carried no skill (``docs/results.md``).
2. **Starts**: the variable matching of :mod:`~workers.core.correspondence.matching` (both
   sign flips), its position–velocity pairs kept together
   (:mod:`~workers.core.correspondence.kinematics`) and each refined by a search through
   ``Φ̂_X`` (:mod:`~workers.core.correspondence.search`, ``search_moves`` > 0, the default);
   the identity where the spaces have one size, and random affine maps; each matched
   variable's mean and spread matched at the episode starts.
3. **Refinement** (``updates`` > 0; off by default): each start's state scales and offsets,
   by the dynamics both ways (:mod:`~workers.core.correspondence.refine`), the structure and
   the action map kept. A free map refined one way through ``Φ̂_X`` games the model (its
   ratio fell below the true map's and the skill was lost); both ways it does not, and it
   cut the HalfCheetah twin's state error from 0.017–0.030 to 0.007–0.008 of the range, yet
   the source acted *worse* through the refined maps (skill ratio 0.08–0.15 against 0.0–0.68),
   and on InvertedPendulum it kept no more seeds: so it is off.
4. **Ranking**: each start by its forward dynamics ratio on held-out target transitions
   (:mod:`~workers.core.correspondence.dynamics_error`), or, when refined, by its two-way
   ratio on held-out rows of both sampling phases (where a start's state map is invertible);
   the best one is kept. A map that moves nothing has nothing to predict: its ratio is
   infinite.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from workers.core.configs import config_from_dict, config_to_dict
from workers.core.correspondence.affine import AffineMap
from workers.core.correspondence.dynamics_error import DynamicsError, dynamics_error
from workers.core.correspondence.kinematics import keep_pairs_together, kinematic_pairs
from workers.core.correspondence.matching import ActionGroups, MatchingData, linear_matching
from workers.core.correspondence.refine import (
    invertible,
    refine_scales,
    target_transition_model,
    two_way_error,
)
from workers.core.correspondence.search import Matching, SearchSpace, search_matching
from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import ModelConfig, Regressors
from workers.core.seeding import Stream, derive_seed, numpy_generator, torch_generator
from workers.core.stopping import StopCheck, StoppedError

SUMMARY_FILE = "dynamics.json"


@dataclass(frozen=True)
class DynamicsMapConfig:
    """Settings of the dynamics-consistent affine fit."""

    updates: int = 0
    """Adam updates of each start's state scales and offsets by the dynamics both ways
    (0, the default: the matched moments, ranked by the forward ratio; see the module
    docstring for why)."""
    lr: float = 0.005
    """Adam learning rate."""
    batch_size: int = 512
    """Transitions of each side per update."""
    random_starts: int = 0
    """Random starts beside the matched ones and the identity."""
    holdout: float = 0.2
    """Share of each side's transitions kept out of the fit to rank the starts."""
    model_epochs: int = 50
    """Epochs of the target's transition model ``Φ̂_Y`` (the backward direction)."""
    search_moves: int = 40
    """Moves of the model-scored search over each matched start's matching
    (:mod:`~workers.core.correspondence.search`; 0: the linear fits' matching as it is)."""
    search_rows: int = 500
    """Fitted target transitions the search scores its candidates on."""
    search_kicks: int = 8
    """Random restarts of the search from its best matching (basin hopping)."""

    def __post_init__(self) -> None:
        if self.updates < 0 or self.batch_size < 1 or self.random_starts < 0:
            raise ValueError("updates and random_starts must be >= 0, batch_size >= 1")
        if self.search_moves < 0 or self.search_rows < 1 or self.search_kicks < 0:
            raise ValueError("search_moves and search_kicks must be >= 0, search_rows >= 1")
        if self.lr <= 0 or not 0 < self.holdout < 1 or self.model_epochs < 1:
            raise ValueError("lr must be positive, holdout in (0, 1), model_epochs >= 1")

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return config_to_dict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> DynamicsMapConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        return config_from_dict(cls, values, "dynamics map")


@dataclass
class DynamicsMap:
    """The fitted maps and how every start fared."""

    states: AffineMap
    actions: AffineMap
    error: DynamicsError
    """The kept start's dynamics error on the held-out transitions."""
    start: str
    """Which start it came from (``matched``, ``matched-flipped``, ``identity``, ``random-i``)."""
    starts: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Each start's held-out dynamics error (JSON form)."""
    seconds: float = 0.0

    def summary(self) -> dict[str, Any]:
        """JSON form, without the maps' arrays."""
        return {
            "start": self.start,
            "error": self.error.to_dict(),
            "starts": self.starts,
            "seconds": self.seconds,
        }

    def save(self, directory: str | Path) -> Path:
        """Write ``dynamics_states.json``, ``dynamics_actions.json`` and ``dynamics.json``."""
        self.states.save(directory, "dynamics_states")
        self.actions.save(directory, "dynamics_actions")
        path = Path(directory) / SUMMARY_FILE
        path.write_text(json.dumps(self.summary()))
        return path

    @staticmethod
    def exists(directory: str | Path) -> bool:
        """Whether ``directory`` holds what :meth:`save` writes."""
        return (Path(directory) / SUMMARY_FILE).exists()

    @classmethod
    def load(cls, directory: str | Path) -> DynamicsMap:
        """Read what :meth:`save` wrote."""
        summary = json.loads((Path(directory) / SUMMARY_FILE).read_text())
        error = summary["error"]
        ratio = float("inf") if error["ratio"] is None else float(error["ratio"])
        return cls(
            AffineMap.load(directory, "dynamics_states"),
            AffineMap.load(directory, "dynamics_actions"),
            DynamicsError(ratio, error["model_error"], error["change"], error["n_rows"]),
            summary["start"],
            summary["starts"],
            summary["seconds"],
        )


def sampling_phase_of(source: PreparedData, n_rows: int) -> PreparedData:
    """The source's first ``n_rows`` transitions: its own sampling phase (data oldest first).

    All of the source's data where it holds no more than ``2 · n_rows`` (a short run's whole
    data is its early phase anyway).
    """
    if len(source) <= 2 * n_rows:
        return source
    return replace(
        source,
        obs=source.obs[:n_rows],
        actions=source.actions[:n_rows],
        rewards=source.rewards[:n_rows],
        next_obs=source.next_obs[:n_rows],
        state_neighbours=None,
        action_neighbours=None,
    )


def matched_starts(
    source: PreparedData,
    source_models: Regressors,
    target: PreparedData,
    config: DynamicsMapConfig,
    rows: NDArray[np.int64],
    seed: int,
    should_stop: StopCheck | None = None,
) -> dict[str, tuple[AffineMap, AffineMap, dict[str, Any]]]:
    """The linear fits' matching and its sign-negated twin, each searched through ``Φ̂_X``.

    ``source`` is the data to match (its sampling phase); the search scores its candidates
    on the target's ``rows``. Each start comes with what its search did.
    """
    data = MatchingData.of(source, target)
    source_pairs, target_pairs = kinematic_pairs(source), kinematic_pairs(target)
    order, signs = keep_pairs_together(*linear_matching(data), source_pairs, target_pairs)

    def maps_of(matching: Matching) -> tuple[AffineMap, AffineMap]:
        states = data.state_map(matching.order, matching.signs, matching.spreads_at_starts)
        return states, data.action_map(matching.actions)

    def score_of(maps: tuple[AffineMap, AffineMap]) -> float:
        return dynamics_error(target, *maps, source_models, rows).ratio

    def actions_of(matching: Matching) -> ActionGroups:
        return data.action_groups(maps_of(matching)[0])

    dims = (target.obs_dim, target.act_dim)
    space = SearchSpace(maps_of, score_of, dims, source_pairs, target_pairs, actions_of)
    starts: dict[str, tuple[AffineMap, AffineMap, dict[str, Any]]] = {}
    for name, flip in (("matched", 1.0), ("matched-flipped", -1.0)):
        states = data.state_map(order, signs * flip)
        start = Matching(order, signs * flip, data.action_groups(states))
        if not config.search_moves:
            starts[name] = (*maps_of(start), {})
            continue
        rng = np.random.default_rng(derive_seed(seed, Stream.UPDATE_NOISE, 1 if flip > 0 else 2))
        found = search_matching(
            start, space, config.search_moves, config.search_kicks, rng, should_stop
        )
        searched = {
            "start_ratio": found.start_score,
            "ratio": found.score,
            "moves": found.moves,
            "evaluations": found.evaluations,
            "kicks_kept": found.kicks_kept,
            "spreads_at_starts": found.matching.spreads_at_starts,
        }
        starts[name] = (*found.maps, {"search": searched})
    return starts


def other_starts(
    source: PreparedData, target: PreparedData, config: DynamicsMapConfig, seed: int
) -> dict[str, tuple[AffineMap, AffineMap]]:
    """The identity where the spaces have one size, and ``random_starts`` random maps."""
    starts = {}
    if source.obs_dim == target.obs_dim and source.act_dim == target.act_dim:
        starts["identity"] = (
            AffineMap.identity(source.obs_dim),
            AffineMap.identity(source.act_dim),
        )
    rng = numpy_generator(seed, Stream.NETWORK_INIT)
    for i in range(config.random_starts):
        starts[f"random-{i}"] = (
            AffineMap.random(rng, source.obs_dim, target.obs_dim),
            AffineMap.random(rng, source.act_dim, target.act_dim),
        )
    return starts


def _split(n: int, holdout: float, rng: np.random.Generator) -> tuple[NDArray[np.int64], ...]:
    """(held-out rows, fitted rows) of ``n``."""
    order = rng.permutation(n)
    n_held = max(1, round(holdout * n))
    return order[:n_held], order[n_held:]


def fit_dynamics_map(
    source: PreparedData,
    source_models: Regressors,
    target: PreparedData,
    config: DynamicsMapConfig | None = None,
    seed: int = 0,
    should_stop: StopCheck | None = None,
) -> DynamicsMap:
    """Affine target → source maps of states and actions that respect the dynamics.

    Raises:
        StoppedError: ``should_stop`` said so between starts or fitting ``Φ̂_Y``.
    """
    config = config or DynamicsMapConfig()
    started = time.perf_counter()
    like = sampling_phase_of(source, len(target))
    rng = numpy_generator(seed, Stream.UPDATE_NOISE)
    (held_y, fit_y), (held_x, fit_x) = (
        _split(len(target), config.holdout, rng),
        _split(len(like), config.holdout, rng),
    )
    models = None
    if config.updates:  # Φ̂_Y is needed for the backward direction only
        target_model = target_transition_model(
            target, ModelConfig(epochs=config.model_epochs, patience=5), seed, should_stop
        )
        models = (source_models.to("cpu"), target_model)
    generator = torch_generator(seed, Stream.UPDATE_NOISE)
    steps = (config.updates, config.batch_size, config.lr)
    search_rows = fit_y[: config.search_rows]
    starts = matched_starts(like, source_models, target, config, search_rows, seed, should_stop)
    starts.update({n: (*m, {}) for n, m in other_starts(like, target, config, seed).items()})
    results: dict[str, tuple[AffineMap, AffineMap, DynamicsError, float, dict[str, Any]]] = {}
    for name, (*start, found) in starts.items():
        if should_stop is not None and should_stop():
            raise StoppedError("fitting the dynamics map was stopped")
        maps, two_way = (start[0], start[1]), float("inf")
        if models is not None and invertible(maps[0]):
            maps = refine_scales(maps, (target, like), (fit_y, fit_x), models, steps, generator)
            two_way = two_way_error(maps, (target, like), (held_y, held_x), models)
        forward = dynamics_error(target, *maps, source_models, held_y)
        results[name] = (*maps, forward, two_way, found)
    ranked_two_way = any(np.isfinite(r[3]) for r in results.values())
    best = min(results, key=lambda n: results[n][3] if ranked_two_way else results[n][2].ratio)
    states, actions, error = results[best][:3]
    summaries = {
        name: {**r[2].to_dict(), "two_way_ratio": r[3] if np.isfinite(r[3]) else None, **r[4]}
        for name, r in results.items()
    }
    return DynamicsMap(states, actions, error, best, summaries, time.perf_counter() - started)
