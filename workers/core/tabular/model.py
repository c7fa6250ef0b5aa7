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
    inner: Any = env.unwrapped  # the family's own attributes
    family_name = type(inner).__name__
    limit = env.spec.max_episode_steps if env.spec is not None else None
    grid = tabular_grid(env)
    empty_f, empty_i = np.zeros(1), np.zeros(1, np.int64)
    table: tuple[np.ndarray, ...] = (
        np.zeros((1, 1, 1), np.int64), np.ones((1, 1, 1)), np.zeros((1, 1, 1)),
        np.zeros((1, 1, 1), np.bool_),
    )  # fmt: skip
    isd = np.ones(1)
    levels = empty_f
    if _wrappers(env) - PLAIN_WRAPPERS:
        return None  # a wrapper the kernels do not model (e.g. a reward variant)
    if grid is None:
        if not (hasattr(inner, "P") and hasattr(inner, "initial_state_distrib")):
            return None
        if getattr(inner, "fickle_passenger", False):
            return None  # Taxi's fickle passenger changes the destination outside ``P``
        family, params = kernels.TABLE, empty_f
        table = _transition_table(inner)
        isd = np.cumsum(np.asarray(inner.initial_state_distrib, dtype=np.float64))
        isd[-1] = 1.0
        pairs, rest = np.zeros((0, 2), np.int64), empty_i
        bins, low, high = empty_i, empty_f, empty_f
    else:
        if family_name == "MountainCarEnv":
            family = kernels.MOUNTAIN_CAR
            params = np.array(
                [inner.force, inner.gravity, inner.max_speed, inner.min_position,
                 inner.max_position, inner.goal_position, inner.goal_velocity], dtype=np.float64,
            )  # fmt: skip
        elif family_name == "PendulumEnv":
            family = kernels.PENDULUM
            params = np.array(
                [inner.g, inner.m, inner.l, inner.dt, inner.max_speed, inner.max_torque],
                dtype=np.float64,
            )
            action_wrapper = _find(env, DiscretizeAction)
            if action_wrapper is None:
                return None
            levels = action_wrapper.levels[:, 0].astype(np.float64)
        elif (
            family_name == "AcrobotEnv"
            and inner.book_or_nips == "book"
            and inner.torque_noise_max == 0
        ):
            family = kernels.ACROBOT
            params = np.array([inner.dt], dtype=np.float64)
            levels = np.asarray(inner.AVAIL_TORQUE, dtype=np.float64)
        else:
            return None
        paired = {i for pair in grid.angle_pairs for i in pair}
        dim = int(np.prod(env.unwrapped.observation_space.shape or (1,)))
        pairs = np.array(grid.angle_pairs, dtype=np.int64).reshape(-1, 2)
        rest = np.array([i for i in range(dim) if i not in paired], dtype=np.int64)
        bins = np.array(grid.bins, dtype=np.int64)
        low, high = np.array(grid.low), np.array(grid.high)
    nxt, cumulative, rewards, terminals = table
    return TabularModel(
        family=family,
        n_states=int(env.observation_space.n),
        n_actions=int(env.action_space.n),
        max_steps=episode_cap(limit),
        params=params,
        levels=levels,
        nxt=nxt,
        cumulative=cumulative,
        rewards=rewards,
        terminals=terminals,
        isd_cumulative=isd,
        pairs=pairs,
        rest=rest,
        bins=bins,
        low=low,
        high=high,
    )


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
