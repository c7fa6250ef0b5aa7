"""Build a Gymnasium environment from a :class:`TaskSpec`, and describe its spaces."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from workers.core.envs.discretize import discretize_env
from workers.core.envs.registry import env_spec
from workers.core.envs.rewards import env_family, wrap_reward
from workers.core.envs.spec import TaskSpec


class TaskSpecError(ValueError):
    """A task spec that cannot be turned into an environment; ``field`` names the culprit."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


def make_env(spec: TaskSpec, seed: int | None = None) -> gym.Env[Any, Any]:
    """Create the environment of a task, reward variant applied.

    Args:
        spec: The task. Any registered Gymnasium id works, third-party ids included
            (``"module:EnvId-v0"`` imports the module that registers it).
        seed: If given, seeds the action and observation spaces (the env itself is seeded
            by its first ``reset(seed=...)``, which is the caller's to make).

    Raises:
        TaskSpecError: for an unknown id, bad kwargs, a reward variant the env lacks, or a
            grid that does not fit the env.
    """
    try:
        env_spec(spec.env_id)  # imports a "module:" prefix; unknown or deprecated ids fail
    except gym.error.Error as exc:
        raise TaskSpecError("env_id", f"{spec.env_id!r} cannot be used: {exc}") from exc
    except ModuleNotFoundError as exc:
        raise TaskSpecError(
            "env_id", f"cannot import the module of {spec.env_id!r}: {exc}"
        ) from exc
    try:
        env = gym.make(spec.env_id, **spec.env_kwargs)
    except gym.error.DependencyNotInstalled as exc:
        raise TaskSpecError("env_id", f"{spec.env_id} needs a package: {exc}") from exc
    except Exception as exc:  # an env rejecting its kwargs may raise anything
        raise TaskSpecError(
            "env_kwargs",
            f"{spec.env_id} rejected env_kwargs {spec.env_kwargs}: {type(exc).__name__}: {exc}",
        ) from exc
    try:
        env = wrap_reward(env, spec.reward)
    except ValueError as exc:
        env.close()
        raise TaskSpecError("reward", str(exc)) from exc
    if spec.discretize is not None:
        try:
            env = discretize_env(env, spec.discretize)
        except (ValueError, TypeError) as exc:
            env.close()
            raise TaskSpecError("discretize", str(exc)) from exc
    if seed is not None:
        env.action_space.seed(seed)
        env.observation_space.seed(seed)
    return env


@dataclass(frozen=True)
class SpaceInfo:
    """What a space is, in plain JSON-able terms.

    Attributes:
        kind: ``"box"`` (continuous), ``"discrete"``, or the lower-cased class name of any
            other space (``"multidiscrete"``, ``"dict"``...), which the core reports but whose
            algorithms come later.
        shape: The shape of one element.
        n: Number of elements of a discrete space, else ``None``.
        low: Lower bounds of a box (may hold ``-inf``), else ``None``.
        high: Upper bounds of a box (may hold ``inf``), else ``None``.
    """

    kind: str
    shape: tuple[int, ...]
    n: int | None = None
    low: tuple[float, ...] | None = None
    high: tuple[float, ...] | None = None

    @property
    def is_continuous(self) -> bool:
        """Whether the space is a flat real box."""
        return self.kind == "box" and len(self.shape) == 1

    @property
    def dim(self) -> int:
        """Number of variables of a box, 1 for a discrete space."""
        return int(np.prod(self.shape)) if self.shape else 1

    def to_dict(self) -> dict[str, Any]:
        """JSON form; infinite bounds are written as ``None``."""

        def finite_or_none(values: tuple[float, ...] | None) -> list[float | None] | None:
            if values is None:
                return None
            return [v if np.isfinite(v) else None for v in values]

        return {
            "kind": self.kind,
            "shape": list(self.shape),
            "n": self.n,
            "low": finite_or_none(self.low),
            "high": finite_or_none(self.high),
        }


def describe_space(space: gym.Space[Any]) -> SpaceInfo:
    """Describe a Gymnasium space."""
    if isinstance(space, gym.spaces.Box):
        return SpaceInfo(
            kind="box",
            shape=tuple(int(d) for d in space.shape),
            low=tuple(float(v) for v in np.asarray(space.low, dtype=np.float64).ravel()),
            high=tuple(float(v) for v in np.asarray(space.high, dtype=np.float64).ravel()),
        )
    if isinstance(space, gym.spaces.Discrete):
        return SpaceInfo(kind="discrete", shape=(), n=int(space.n))
    shape = tuple(int(d) for d in space.shape) if space.shape is not None else ()
    return SpaceInfo(kind=type(space).__name__.lower(), shape=shape)


@dataclass(frozen=True)
class EnvInfo:
    """The spaces of a task's environment and its episode limit."""

    observation: SpaceInfo
    action: SpaceInfo
    max_episode_steps: int | None

    def to_dict(self) -> dict[str, Any]:
        """JSON form (what a worker's probe job reports)."""
        return {
            "observation_space": self.observation.to_dict(),
            "action_space": self.action.to_dict(),
            "max_episode_steps": self.max_episode_steps,
        }


def describe_env(env: gym.Env[Any, Any]) -> EnvInfo:
    """Describe an environment's observation and action spaces."""
    limit = env.spec.max_episode_steps if env.spec is not None else None
    return EnvInfo(describe_space(env.observation_space), describe_space(env.action_space), limit)


def probe_task(spec: TaskSpec) -> EnvInfo:
    """Build the task's env once, describe it, and close it."""
    env = make_env(spec)
    try:
        return describe_env(env)
    finally:
        env.close()


def is_discrete_task(spec: TaskSpec) -> bool:
    """Whether a task's (possibly discretised) spaces are both discrete: Chapter 4's kind."""
    env = make_env(spec)
    try:
        return isinstance(env.observation_space, gym.spaces.Discrete) and isinstance(
            env.action_space, gym.spaces.Discrete
        )
    finally:
        env.close()


def task_family(spec: TaskSpec) -> str:
    """The class name of the task's innermost env (:func:`~workers.core.envs.rewards.env_family`).

    Built once and closed, for what must be known before the task's trainer is built (its
    budget: phases differ for HalfCheetah and the pendulums).
    """
    env = make_env(spec)
    try:
        return env_family(env)
    finally:
        env.close()
