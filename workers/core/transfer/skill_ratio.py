"""Can the chosen source act at all through its maps? The skill ratio.

``skill ratio = (R_mapped − R_random) / (R_source − R_random)``: the source policy's return
on the target through the maps, against a uniform-random policy's on the target (0) and the
source policy's own on its own task (1). A map that carries the skill scores near 1; one that
feeds the policy meaningless states scores near 0 (or below, where acting wrongly costs more
than acting at random).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from workers.core.envs import TaskSpec, make_env
from workers.core.seeding import Stream, derive_seed

SKILL_RATIO_KEY = 5_120_602
"""Splits these episodes' seeds off the evaluation stream."""

ObsPolicy = Callable[[NDArray[np.floating]], NDArray[np.floating]]
"""Actions ``(1, |A|)`` for observations ``(1, |S|)`` (env units)."""


def policy_returns(
    task: TaskSpec,
    act: ObsPolicy | None,
    episodes: int,
    seed: int,
    max_steps: int | None = None,
) -> list[float]:
    """Undiscounted returns of ``act`` on ``task`` (``None``: uniform-random actions).

    ``max_steps`` cuts each episode there (as the judge's windows do).
    """
    env = make_env(task)
    space = env.action_space
    assert isinstance(space, gym.spaces.Box), "a skill ratio needs continuous actions"
    returns = []
    try:
        for episode in range(episodes):
            episode_seed = derive_seed(seed, Stream.EVALUATION, SKILL_RATIO_KEY, episode)
            env.action_space.seed(episode_seed)
            obs, _ = env.reset(seed=episode_seed)
            total, done, steps = 0.0, False, 0
            while not done and (max_steps is None or steps < max_steps):
                steps += 1
                if act is None:
                    action = env.action_space.sample()
                else:  # clipped to the box, as the trainer clips what a behaviour policy asks
                    action = np.clip(act(obs[None])[0], space.low, space.high)
                obs, reward, terminated, truncated, _ = env.step(action)
                total += float(reward)
                done = bool(terminated or truncated)
            returns.append(total)
    finally:
        env.close()
    return returns


@dataclass(frozen=True)
class SkillRatio:
    """A mapped policy's returns beside its two references."""

    mapped: float
    """Mean return of the source policy through the maps, on the target."""
    random: float
    """Mean return of uniform-random actions on the target."""
    source: float
    """Mean return of the source policy on its own task."""

    @property
    def ratio(self) -> float | None:
        """``(mapped − random) / (source − random)``; ``None`` where the source is no better."""
        gap = self.source - self.random
        return None if gap <= 0 else (self.mapped - self.random) / gap

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "ratio": self.ratio,
            "mapped": self.mapped,
            "random": self.random,
            "source": self.source,
        }


def skill_ratio(mapped: list[float], random: list[float], source: list[float]) -> SkillRatio:
    """The :class:`SkillRatio` of three sets of episode returns."""
    return SkillRatio(float(np.mean(mapped)), float(np.mean(random)), float(np.mean(source)))


REFERENCE_EPISODES = 5
"""Uniform-random episodes behind a recorded transfer's ``R_random``."""


def window_source_return(source_return: float, window: int, max_episode_steps: int | None) -> float:
    """The source's own return, scaled to an episode cut at ``window`` steps.

    A judged candidate's episode is cut at the judge's window, the source's stored return is
    of whole episodes: the scale assumes the reward is spread evenly over an episode (true of
    a balancing pendulum, and of a gait once running), and is 1 where the window is longer.
    """
    if max_episode_steps is None or window >= max_episode_steps:
        return source_return
    return source_return * window / max_episode_steps


def random_return(task: TaskSpec, seed: int, max_steps: int | None = None) -> float:
    """``R_random``: the mean of :data:`REFERENCE_EPISODES` uniform-random episodes."""
    return float(np.mean(policy_returns(task, None, REFERENCE_EPISODES, seed, max_steps)))


def measure_skill_ratio(
    task: TaskSpec, guide: ObsPolicy, source_return: float, episodes: int, seed: int
) -> SkillRatio:
    """A source policy's skill ratio through its maps (``guide``) on ``task``.

    ``R_source`` is the source's own stored return (its entry's final evaluation), so its
    task is not run again; the guide and the random policy act ``episodes`` whole episodes
    each on a fresh copy of ``task``.
    """
    mapped = policy_returns(task, guide, episodes, seed)
    random = policy_returns(task, None, max(episodes, REFERENCE_EPISODES), seed)
    return SkillRatio(float(np.mean(mapped)), float(np.mean(random)), float(source_return))
