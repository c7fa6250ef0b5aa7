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

import numpy as np
from numpy.typing import NDArray

from workers.core.envs import TaskSpec, make_env
from workers.core.seeding import Stream, derive_seed

SKILL_RATIO_KEY = 5_120_602
"""Splits these episodes' seeds off the evaluation stream."""

ObsPolicy = Callable[[NDArray[np.floating]], NDArray[np.floating]]
"""Actions ``(1, |A|)`` for observations ``(1, |S|)`` (env units)."""


def policy_returns(task: TaskSpec, act: ObsPolicy | None, episodes: int, seed: int) -> list[float]:
    """Undiscounted returns of ``act`` on ``task`` (``None``: uniform-random actions)."""
    env = make_env(task)
    returns = []
    try:
        for episode in range(episodes):
            episode_seed = derive_seed(seed, Stream.EVALUATION, SKILL_RATIO_KEY, episode)
            env.action_space.seed(episode_seed)
            obs, _ = env.reset(seed=episode_seed)
            total, done = 0.0, False
            while not done:
                action = env.action_space.sample() if act is None else act(obs[None])[0]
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
