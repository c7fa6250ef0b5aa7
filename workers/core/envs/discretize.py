"""Discretised tasks (seed Chapter 4): uniform grids over observations and action levels.

Chapter 4's method needs finite state and action spaces, so the seed discretised Acrobot,
Mountain Car and Pendulum (Table 4.1). The seed gives only the sizes; these are the grids used
here (``discretize: "seed"``):

============  ==================================================  =========  =========
task          state variables, bins, range                        states     actions
============  ==================================================  =========  =========
Acrobot-v1    θ₁ 10 on [-π, π], θ₂ 10 on [-π, π],                 6,400      3 (its own)
              θ̇₁ 8 on [-4π, 4π], θ̇₂ 8 on [-9π, 9π]
MountainCar   position 20 on [-1.2, 0.6], velocity 20 on          400        3 (its own)
              [-0.07, 0.07]
Pendulum-v1   θ 32 on [-π, π], θ̇ 20 on [-8, 8]                    640        20 torques,
                                                                             linspace(-2, 2)
============  ==================================================  =========  =========

The angles are read from their (cos, sin) observation pairs with ``atan2``. Any other task can
use an explicit grid over its raw observation variables (``{"bins", "low", "high",
"actions"}``); values outside ``[low, high]`` fall in the edge cells. A state's index is the
row-major (C order) flattening of its cell coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

SEED_PRESET = "seed"


@dataclass(frozen=True)
class Grid:
    """A uniform grid over an env's state variables, and levels for its actions.

    Attributes:
        bins: Cells per state variable.
        low: Lower edge of each variable's range.
        high: Upper edge of each variable's range.
        angle_pairs: ``(cos index, sin index)`` observation pairs read as one angle each;
            the state variables are these angles first, then the other observation variables
            in order.
        action_levels: Evenly spaced levels per continuous action variable (``None``: the
            action space is already discrete).
    """

    bins: tuple[int, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    angle_pairs: tuple[tuple[int, int], ...] = ()
    action_levels: int | None = None

    def __post_init__(self) -> None:
        if not (len(self.bins) == len(self.low) == len(self.high) > 0):
            raise ValueError("bins, low and high need one entry per state variable")
        if any(b < 1 for b in self.bins):
            raise ValueError("every variable needs at least 1 bin")
        if any(
            not (math.isfinite(lo) and math.isfinite(hi) and lo < hi)
            for lo, hi in zip(self.low, self.high, strict=True)
        ):
            raise ValueError("each range needs finite low < high")
        if self.action_levels is not None and self.action_levels < 2:
            raise ValueError("actions needs at least 2 levels")

    @property
    def n_states(self) -> int:
        """Number of grid cells."""
        return int(np.prod(self.bins))

    def features(self, observations: np.ndarray) -> np.ndarray:
        """The state variables of observations ``(..., obs_dim)``: angles first, then the rest."""
        obs = np.asarray(observations, dtype=np.float64)
        paired = {i for pair in self.angle_pairs for i in pair}
        angles = [np.arctan2(obs[..., s], obs[..., c]) for c, s in self.angle_pairs]
        rest = [obs[..., i] for i in range(obs.shape[-1]) if i not in paired]
        return np.stack(angles + rest, axis=-1)

    def index(self, observations: np.ndarray) -> np.ndarray:
        """The cell index of each observation (``(..., obs_dim)`` → ``(...)`` int64)."""
        x = self.features(observations)
        if x.shape[-1] != len(self.bins):
            raise ValueError(f"the grid has {len(self.bins)} variables, the env {x.shape[-1]}")
        low, high = np.asarray(self.low), np.asarray(self.high)
        bins = np.asarray(self.bins)
        cells = np.floor((x - low) / (high - low) * bins).astype(np.int64)
        cells = np.clip(cells, 0, bins - 1)
        flat: np.ndarray = np.ravel_multi_index(tuple(np.moveaxis(cells, -1, 0)), self.bins)
        return flat


SEED_GRIDS: dict[str, Grid] = {
    "AcrobotEnv": Grid(
        bins=(10, 10, 8, 8),
        low=(-math.pi, -math.pi, -4 * math.pi, -9 * math.pi),
        high=(math.pi, math.pi, 4 * math.pi, 9 * math.pi),
        angle_pairs=((0, 1), (2, 3)),
    ),
    "MountainCarEnv": Grid(bins=(20, 20), low=(-1.2, -0.07), high=(0.6, 0.07)),
    "PendulumEnv": Grid(
        bins=(32, 20),
        low=(-math.pi, -8.0),
        high=(math.pi, 8.0),
        angle_pairs=((0, 1),),
        action_levels=20,
    ),
}
"""Table 4.1's sizes: Acrobot 6400×3, Mountain Car 400×3, Pendulum 640×20."""

GRID_KEYS = frozenset({"bins", "low", "high", "actions"})


def grid_for(discretize: str | dict[str, Any], env: gym.Env[Any, Any]) -> Grid:
    """The grid a task's ``discretize`` field names for its (un-discretised) env.

    Raises:
        ValueError: for an unknown preset, a preset the env has none of, or a bad grid.
    """
    family = type(env.unwrapped).__name__
    if isinstance(discretize, str):
        if discretize != SEED_PRESET:
            raise ValueError(f"unknown preset {discretize!r}; the one preset is 'seed'")
        if family not in SEED_GRIDS:
            names = "Acrobot-v1, MountainCar-v0, Pendulum-v1"
            raise ValueError(f"'seed' grids exist for {names} only, not {family}")
        return SEED_GRIDS[family]
    unknown = set(discretize) - GRID_KEYS
    if unknown or not {"bins", "low", "high"} <= set(discretize):
        raise ValueError(f"a grid has keys bins, low, high and optional actions, not {unknown}")
    grid = Grid(
        bins=tuple(int(b) for b in discretize["bins"]),
        low=tuple(float(v) for v in discretize["low"]),
        high=tuple(float(v) for v in discretize["high"]),
        action_levels=discretize.get("actions"),
    )
    dim = int(np.prod(env.observation_space.shape or (1,)))
    if len(grid.bins) != dim:
        raise ValueError(f"the grid has {len(grid.bins)} variables; {family} observes {dim}")
    return grid


def action_levels(space: gym.spaces.Box, levels: int) -> np.ndarray:
    """Every combination of ``levels`` evenly spaced values per action variable, ``(n, dim)``."""
    axes = [np.linspace(lo, hi, levels) for lo, hi in zip(space.low, space.high, strict=True)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=-1).astype(space.dtype)


class DiscretizeObservation(gym.ObservationWrapper[np.int64, Any, Any]):
    """Observations become the index of their grid cell (a ``Discrete(n_states)`` space)."""

    def __init__(self, env: gym.Env[Any, Any], grid: Grid) -> None:
        super().__init__(env)
        if not isinstance(env.observation_space, gym.spaces.Box):
            raise ValueError("only a Box observation space can be discretised")
        self.grid = grid
        self.observation_space = gym.spaces.Discrete(grid.n_states)

    def observation(self, observation: Any) -> np.int64:
        """The cell of one observation."""
        return np.int64(self.grid.index(np.asarray(observation)))


class DiscretizeAction(gym.ActionWrapper[Any, np.int64, Any]):
    """Actions become indices into a table of evenly spaced levels of a Box action."""

    def __init__(self, env: gym.Env[Any, Any], levels: int) -> None:
        super().__init__(env)
        if not isinstance(env.action_space, gym.spaces.Box):
            raise ValueError("only a Box action space can be discretised")
        self.levels = action_levels(env.action_space, levels)
        self.action_space = gym.spaces.Discrete(len(self.levels))

    def action(self, action: Any) -> np.ndarray:
        """The continuous action of an index."""
        level: np.ndarray = self.levels[int(action)]
        return level


def discretize_env(env: gym.Env[Any, Any], discretize: str | dict[str, Any]) -> gym.Env[Any, Any]:
    """Wrap an env with the grid ``discretize`` names (observations, then actions)."""
    grid = grid_for(discretize, env)
    wrapped: gym.Env[Any, Any] = DiscretizeObservation(env, grid)
    if grid.action_levels is not None:
        wrapped = DiscretizeAction(wrapped, grid.action_levels)
    elif not isinstance(env.action_space, gym.spaces.Discrete):
        raise ValueError("a continuous action space needs 'actions' levels to be discretised")
    return wrapped


def tabular_grid(env: gym.Env[Any, Any]) -> Grid | None:
    """The grid a wrapped env was discretised with, if any."""
    current: Any = env
    while isinstance(current, gym.Wrapper):
        if isinstance(current, DiscretizeObservation):
            return current.grid
        current = current.env
    return None
