"""What the compiled kernels need to know of a discrete (or discretised) task."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from workers.core.envs.discretize import DiscretizeAction, tabular_grid
from workers.core.tabular import kernels


@dataclass(frozen=True)
class TabularModel:
    """A task as the kernels step it: a family code plus its arrays.

    Attributes:
        family: One of the kernel family codes (``kernels.TABLE`` ...).
        n_states: Size of the (discretised) state space.
        n_actions: Size of the (discretised) action space.
        max_steps: The env's time limit, in steps (at most ``MAX_EPISODE_STEPS``).
        params: Physical constants of a classic-control family.
        levels: The continuous value of each action (torques), if the family has them.
        nxt, cumulative, rewards, terminals: A toy-text transition table ``(S, A, outcomes)``:
            next state, cumulative probability, reward and termination of each outcome.
        isd_cumulative: Cumulative initial-state distribution of a toy-text env.
        pairs, rest, bins, low, high: The grid (angle pairs, other variables, bins, range).
    """

    family: int
    n_states: int
    n_actions: int
    max_steps: int
    params: np.ndarray
    levels: np.ndarray
    nxt: np.ndarray
    cumulative: np.ndarray
    rewards: np.ndarray
    terminals: np.ndarray
    isd_cumulative: np.ndarray
    pairs: np.ndarray
    rest: np.ndarray
    bins: np.ndarray
    low: np.ndarray
    high: np.ndarray

    def kernel_args(self) -> tuple[Any, ...]:
        """The leading arguments of :func:`kernels.run_episodes`."""
        return (
            self.family, self.params, self.levels, self.nxt, self.cumulative, self.rewards,
            self.terminals, self.isd_cumulative, self.pairs, self.rest, self.bins, self.low,
            self.high,
        )  # fmt: skip


PLAIN_WRAPPERS = frozenset(
    {"TimeLimit", "OrderEnforcing", "PassiveEnvChecker", "DiscretizeObservation",
     "DiscretizeAction"}
)  # fmt: skip
"""Wrappers that change nothing the kernels compute (or that they model)."""

DEFAULT_MAX_STEPS = 10_000
"""The episode cap of an env registered without a time limit."""

MAX_EPISODE_STEPS = 1_000_000
"""The longest episode the worker runs, whatever the task's time limit: a compiled episode
runs to its end without a stop check (about 0.01-0.1 s at this length), so a cancel is seen
within one episode even under a limit of 10^12 steps."""


def episode_cap(limit: int | None) -> int:
    """Steps an episode may take under the time limit ``limit`` (``None``: no limit)."""
    return min(int(limit), MAX_EPISODE_STEPS) if limit else DEFAULT_MAX_STEPS


def _transition_table(env: Any) -> tuple[np.ndarray, ...]:
    """``P[s][a] = [(prob, next, reward, terminated), ...]`` as padded arrays."""
    n_states, n_actions = int(env.observation_space.n), int(env.action_space.n)
    outcomes = max(len(env.P[s][a]) for s in range(n_states) for a in range(n_actions))
    nxt = np.zeros((n_states, n_actions, outcomes), np.int64)
    cumulative = np.ones((n_states, n_actions, outcomes))
    rewards = np.zeros((n_states, n_actions, outcomes))
    terminals = np.zeros((n_states, n_actions, outcomes), np.bool_)
    for s in range(n_states):
        for a in range(n_actions):
            row = env.P[s][a]
            probs = np.cumsum([p for p, *_ in row])
            for j, (_, s2, r, done) in enumerate(row):
                nxt[s, a, j], rewards[s, a, j], terminals[s, a, j] = s2, r, done
            cumulative[s, a, : len(row)] = probs
            # A padded outcome repeats the last real one (reached only by rounding).
            nxt[s, a, len(row) :] = nxt[s, a, len(row) - 1]
            rewards[s, a, len(row) :] = rewards[s, a, len(row) - 1]
            terminals[s, a, len(row) :] = terminals[s, a, len(row) - 1]
    return nxt, cumulative, rewards, terminals


def tabular_model(env: gym.Env[Any, Any]) -> TabularModel | None:
    """The kernel model of a made env, or ``None`` when only the generic loop can run it.

    Supported: toy-text envs with a transition table ``P`` and no wrapper that changes their
    reward or observations, and Acrobot ("book" dynamics, no torque noise), MountainCar and
    Pendulum discretised by a :class:`~workers.core.envs.discretize.Grid`.
    """
    if not isinstance(env.observation_space, gym.spaces.Discrete) or not isinstance(
        env.action_space, gym.spaces.Discrete
    ):
        return None
    if _wrappers(env) - PLAIN_WRAPPERS:
        return None  # a wrapper the kernels do not model (e.g. a reward variant)
    grid = tabular_grid(env)
    fields = _table_fields(env) if grid is None else _physics_fields(env, grid)
    if fields is None:
        return None
    limit = env.spec.max_episode_steps if env.spec is not None else None
    return TabularModel(
        n_states=int(env.observation_space.n),
        n_actions=int(env.action_space.n),
        max_steps=episode_cap(limit),
        **fields,
    )


_NO_ARRAY_F, _NO_ARRAY_I = np.zeros(1), np.zeros(1, np.int64)


def _table_fields(env: gym.Env[Any, Any]) -> dict[str, Any] | None:
    """A toy-text env's transition table (``P``) and initial-state distribution."""
    inner: Any = env.unwrapped
    if not (hasattr(inner, "P") and hasattr(inner, "initial_state_distrib")):
        return None
    if getattr(inner, "fickle_passenger", False):
        return None  # Taxi's fickle passenger changes the destination outside ``P``
    nxt, cumulative, rewards, terminals = _transition_table(inner)
    isd = np.cumsum(np.asarray(inner.initial_state_distrib, dtype=np.float64))
    isd[-1] = 1.0
    return {
        "family": kernels.TABLE, "params": _NO_ARRAY_F, "levels": _NO_ARRAY_F, "nxt": nxt,
        "cumulative": cumulative, "rewards": rewards, "terminals": terminals,
        "isd_cumulative": isd, "pairs": np.zeros((0, 2), np.int64), "rest": _NO_ARRAY_I,
        "bins": _NO_ARRAY_I, "low": _NO_ARRAY_F, "high": _NO_ARRAY_F,
    }  # fmt: skip


def _physics_fields(env: gym.Env[Any, Any], grid: Any) -> dict[str, Any] | None:
    """A classic-control env's dynamics parameters and its discretisation grid."""
    dynamics = _physics(env)
    if dynamics is None:
        return None
    family, params, levels = dynamics
    paired = {i for pair in grid.angle_pairs for i in pair}
    dim = int(np.prod(env.unwrapped.observation_space.shape or (1,)))
    return {
        "family": family, "params": params, "levels": levels,
        "nxt": np.zeros((1, 1, 1), np.int64), "cumulative": np.ones((1, 1, 1)),
        "rewards": np.zeros((1, 1, 1)), "terminals": np.zeros((1, 1, 1), np.bool_),
        "isd_cumulative": np.ones(1),
        "pairs": np.array(grid.angle_pairs, dtype=np.int64).reshape(-1, 2),
        "rest": np.array([i for i in range(dim) if i not in paired], dtype=np.int64),
        "bins": np.array(grid.bins, dtype=np.int64),
        "low": np.array(grid.low), "high": np.array(grid.high),
    }  # fmt: skip


def _physics(env: gym.Env[Any, Any]) -> tuple[int, np.ndarray, np.ndarray] | None:
    """``(kernel family, parameters, action levels)`` of a supported classic-control env."""
    inner: Any = env.unwrapped  # the family's own attributes
    name = type(inner).__name__
    if name == "MountainCarEnv":
        params = [inner.force, inner.gravity, inner.max_speed, inner.min_position,
                  inner.max_position, inner.goal_position, inner.goal_velocity]  # fmt: skip
        return kernels.MOUNTAIN_CAR, np.array(params, dtype=np.float64), _NO_ARRAY_F
    if name == "PendulumEnv":
        action_wrapper = _find(env, DiscretizeAction)
        if action_wrapper is None:
            return None
        params = [inner.g, inner.m, inner.l, inner.dt, inner.max_speed, inner.max_torque]
        levels = action_wrapper.levels[:, 0].astype(np.float64)
        return kernels.PENDULUM, np.array(params, dtype=np.float64), levels
    if name == "AcrobotEnv" and inner.book_or_nips == "book" and inner.torque_noise_max == 0:
        levels = np.asarray(inner.AVAIL_TORQUE, dtype=np.float64)
        return kernels.ACROBOT, np.array([inner.dt], dtype=np.float64), levels
    return None


def _wrappers(env: gym.Env[Any, Any]) -> set[str]:
    names = set()
    current: Any = env
    while isinstance(current, gym.Wrapper):
        names.add(type(current).__name__)
        current = current.env
    return names


def _find(env: gym.Env[Any, Any], kind: type[Any]) -> Any:
    current: Any = env
    while isinstance(current, gym.Wrapper):
        if isinstance(current, kind):
            return current
        current = current.env
    return None
