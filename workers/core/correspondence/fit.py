"""Affine state and action maps that respect the source's transition model.

1. **Like with like.** The target's data is its sampling phase: a fresh learner's first
   steps. The source's entry stores its own run oldest first, so its first ``len(D_Y)``
   transitions are the same kind of data (its own sampling phase); the variable matching and
   each variable's scale and offset are taken against those (:func:`sampling_phase_of`). Against
   the source's whole data (a trained policy's states) the same matching found 13 of
   HalfCheetah's 17 variables and the right permutation with the moments of all the data
   carried no skill (``docs/results.md``).
2. **Starts**: the variable matching of :mod:`~workers.core.correspondence.matching` (both
   sign flips), the identity where the spaces have one size, and random affine maps; each
   variable's mean and spread matched.
3. **Refinement** (``updates`` > 0; off by default): Adam on, over target transitions
   ``(s, a, s')`` and affine ``m_S``, ``m_A`` into the source::

       L = ‖Φ̂_X(m_S(s), m_A(a)) − m_S(s')‖² / ‖m_S(s) − m_S(s')‖²        (dynamics, scale-free)
           + λ_support · mean(relu(−x)² + relu(x − 1)²)  over m_S(s), m_A(a)

   It is off because the measurements say so: on the HalfCheetah twin every start refined to a
   ratio *below* the true map's (0.02 against 0.04) and none carried the skill. ``Φ̂_X`` is
   accurate where the source's data lies, and a free map can move the target's states there.
4. **Ranking**: each start by its dynamics ratio on held-out target transitions
   (:mod:`~workers.core.correspondence.dynamics_error`); the best one is kept. The ratio's
   denominator keeps a map from collapsing: a map that moves nothing has nothing to predict.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from workers.core.configs import config_from_dict, config_to_dict
from workers.core.correspondence.affine import AffineMap
from workers.core.correspondence.dynamics_error import DynamicsError, dynamics_error
from workers.core.correspondence.matching import matched_maps
from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import Regressors
from workers.core.seeding import Stream, numpy_generator, torch_generator
from workers.core.stopping import StopCheck, StoppedError

SUMMARY_FILE = "dynamics.json"


@dataclass(frozen=True)
class DynamicsMapConfig:
    """Settings of the dynamics-consistent affine fit."""

    updates: int = 0
    """Adam updates of each start through ``Φ̂_X`` (0: none; see the module docstring)."""
    lr: float = 0.01
    """Adam learning rate."""
    batch_size: int = 512
    """Target transitions per update."""
    random_starts: int = 0
    """Random starts beside the matched ones and the identity (only of use when refined)."""
    support_weight: float = 1.0
    """λ_support: how hard mapped points are kept inside the source's [0, 1] data box."""
    holdout: float = 0.2
    """Share of the target transitions kept out of the fit to rank the starts."""

    def __post_init__(self) -> None:
        if self.updates < 0 or self.batch_size < 1 or self.random_starts < 0:
            raise ValueError("updates and random_starts must be >= 0, batch_size >= 1")
        if self.lr <= 0 or self.support_weight < 0 or not 0 < self.holdout < 1:
            raise ValueError("lr must be positive, support_weight >= 0, holdout in (0, 1)")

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


def _random_map(rng: np.random.Generator, x_dim: int, y_dim: int) -> AffineMap:
    matrix = rng.normal(0.0, 1.0 / np.sqrt(y_dim), (x_dim, y_dim))
    return AffineMap(matrix, 0.5 - matrix @ np.full(y_dim, 0.5))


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


def starting_maps(
    source: PreparedData, target: PreparedData, config: DynamicsMapConfig, seed: int
) -> dict[str, tuple[AffineMap, AffineMap]]:
    """Every start of the fit, by name (``source``: the data to match, its sampling phase)."""
    starts = {
        "matched": matched_maps(source, target),
        "matched-flipped": matched_maps(source, target, flip=True),
    }
    if source.obs_dim == target.obs_dim and source.act_dim == target.act_dim:
        starts["identity"] = (
            AffineMap.identity(source.obs_dim),
            AffineMap.identity(source.act_dim),
        )
    rng = numpy_generator(seed, Stream.NETWORK_INIT)
    for i in range(config.random_starts):
        starts[f"random-{i}"] = (
            _random_map(rng, source.obs_dim, target.obs_dim),
            _random_map(rng, source.act_dim, target.act_dim),
        )
    return starts


def _outside(points: Tensor) -> Tensor:
    return (torch.relu(-points).square() + torch.relu(points - 1.0).square()).sum(dim=1).mean()


def dynamics_loss(
    parameters: list[Tensor],
    batch: tuple[Tensor, Tensor, Tensor],
    models: Regressors,
    support: float,
) -> Tensor:
    """The fit's loss (module docstring) of affine maps ``[M_S, b_S, M_A, b_A]`` on a batch."""
    m_s, b_s, m_a, b_a = parameters
    s, a, s_next = batch
    x, x_next, u = s @ m_s.T + b_s, s_next @ m_s.T + b_s, a @ m_a.T + b_a
    predicted = models.nets.forward("transition", torch.cat([x, u], dim=1))
    error = (predicted - x_next).square().sum(dim=1).mean()
    change = (x - x_next).square().sum(dim=1).mean()
    return error / (change + 1e-12) + support * (_outside(x) + _outside(u))


def refine(
    start: tuple[AffineMap, AffineMap],
    target: PreparedData,
    rows: NDArray[np.int64],
    models: Regressors,
    config: DynamicsMapConfig,
    generator: torch.Generator,
) -> tuple[AffineMap, AffineMap]:
    """``start`` after ``config.updates`` Adam steps of :func:`dynamics_loss` on ``rows``."""
    states, actions = start
    parameters = [
        torch.tensor(v, dtype=torch.float32, requires_grad=True)
        for v in (states.matrix, states.bias, actions.matrix, actions.bias)
    ]
    data = [torch.from_numpy(v[rows]) for v in (target.obs, target.actions, target.next_obs)]
    optimizer = torch.optim.Adam(parameters, lr=config.lr)
    for _ in range(config.updates):
        chosen = torch.randint(len(rows), (min(config.batch_size, len(rows)),), generator=generator)
        loss = dynamics_loss(
            parameters,
            (data[0][chosen], data[1][chosen], data[2][chosen]),
            models,
            config.support_weight,
        )
        grads = torch.autograd.grad(loss, parameters)
        for p, g in zip(parameters, grads, strict=True):
            p.grad = g
        optimizer.step()
    m_s, b_s, m_a, b_a = (p.detach().double().numpy() for p in parameters)
    return AffineMap(m_s, b_s), AffineMap(m_a, b_a)


def fit_dynamics_map(
    source: PreparedData,
    source_models: Regressors,
    target: PreparedData,
    config: DynamicsMapConfig | None = None,
    seed: int = 0,
    should_stop: StopCheck | None = None,
) -> DynamicsMap:
    """Affine target → source maps of states and actions that respect ``Φ̂_X`` (see above).

    Raises:
        StoppedError: ``should_stop`` said so between starts.
    """
    config = config or DynamicsMapConfig()
    started = time.perf_counter()
    models = source_models.to("cpu")
    order = numpy_generator(seed, Stream.UPDATE_NOISE).permutation(len(target))
    n_held = max(1, round(config.holdout * len(target)))
    held, fitted = order[:n_held], order[n_held:]
    generator = torch_generator(seed, Stream.UPDATE_NOISE)
    results: dict[str, tuple[AffineMap, AffineMap, DynamicsError]] = {}
    like = sampling_phase_of(source, len(target))
    for name, start in starting_maps(like, target, config, seed).items():
        if should_stop is not None and should_stop():
            raise StoppedError("fitting the dynamics map was stopped")
        states, actions = (
            refine(start, target, fitted, models, config, generator) if config.updates else start
        )
        results[name] = (states, actions, dynamics_error(target, states, actions, models, held))
    best = min(results, key=lambda n: results[n][2].ratio)
    states, actions, error = results[best]
    return DynamicsMap(
        states, actions, error, best,
        {name: r[2].to_dict() for name, r in results.items()}, time.perf_counter() - started,
    )  # fmt: skip
