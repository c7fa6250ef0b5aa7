"""Reward variants of the seed's six MuJoCo tasks, as Gymnasium wrappers.

* ``dense`` (InvertedPendulum only), Eq. 5.13:
  ``R = C_alive - 0.01 sin(θ)² - (cos(θ) - 1)² - 0.005 θ̇²`` with ``C_alive = 10``, the alive
  bonus of InvertedDoublePendulum. As in InvertedDoublePendulum-v5, the alive bonus is paid only
  on steps that do not terminate.
* ``sparse`` (Fig. 5.10): locomotion tasks give +1 when the agent moved forward during the step
  (its x position grew, i.e. ``info["x_velocity"] > 0``), else 0; the pendulums give +1 while the
  (upper) pole is upright within the environment's own limit, else 0.

Each wrapper keeps the environment's own reward in ``info["original_reward"]``.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

C_ALIVE = 10.0
"""Eq. 5.13's alive bonus: InvertedDoublePendulum-v5's ``healthy_reward``."""

INVERTED_PENDULUM_ANGLE_LIMIT = 0.2
"""InvertedPendulum-v5 terminates once ``|θ| > 0.2`` rad: its own upright limit."""

DOUBLE_PENDULUM_TIP_HEIGHT_LIMIT = 1.0
"""InvertedDoublePendulum-v5 terminates once the tip's height ``y <= 1``: its own limit."""

LOCOMOTION_FAMILIES = frozenset({"HalfCheetahEnv", "HopperEnv", "Walker2dEnv", "SwimmerEnv"})
PENDULUM_FAMILIES = frozenset({"InvertedPendulumEnv", "InvertedDoublePendulumEnv"})


def env_family(env: gym.Env[Any, Any]) -> str:
    """The class name of the innermost environment, e.g. ``"HopperEnv"``."""
    return type(env.unwrapped).__name__


def dense_pendulum_reward(theta: float, theta_dot: float, terminated: bool) -> float:
    """Eq. 5.13 for a pole at angle ``theta`` (rad) turning at ``theta_dot`` (rad/s)."""
    alive = 0.0 if terminated else C_ALIVE
    return float(
        alive - 0.01 * np.sin(theta) ** 2 - (np.cos(theta) - 1.0) ** 2 - 0.005 * theta_dot**2
    )


def pendulum_is_upright(theta: float) -> bool:
    """Whether InvertedPendulum's pole is within the env's own angle limit."""
    return bool(np.isfinite(theta) and abs(theta) <= INVERTED_PENDULUM_ANGLE_LIMIT)


def double_pendulum_is_upright(tip_height: float) -> bool:
    """Whether InvertedDoublePendulum's upper pole tip is above the env's own limit."""
    return bool(tip_height > DOUBLE_PENDULUM_TIP_HEIGHT_LIMIT)


class _RewardWrapper(gym.Wrapper[Any, Any, Any, Any]):
    """Replaces the reward of ``step`` with ``self.reward_of(obs, info)``."""

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["original_reward"] = float(reward)
        return obs, self.reward_of(obs, terminated, info), terminated, truncated, info

    def reward_of(self, obs: Any, terminated: bool, info: dict[str, Any]) -> float:
        """The variant's reward for a step that produced ``obs``, ``terminated``, ``info``."""
        raise NotImplementedError


class DensePendulumReward(_RewardWrapper):
    """InvertedPendulum with the dense reward of Eq. 5.13 (θ = obs[1], θ̇ = obs[3])."""

    def reward_of(self, obs: Any, terminated: bool, info: dict[str, Any]) -> float:  # noqa: D102
        return dense_pendulum_reward(float(obs[1]), float(obs[3]), terminated)


class SparseForwardReward(_RewardWrapper):
    """Locomotion (Fig. 5.10): +1 when the agent moved forward during the step, else 0."""

    def reward_of(self, obs: Any, terminated: bool, info: dict[str, Any]) -> float:  # noqa: D102
        if "x_velocity" not in info:
            raise KeyError("sparse locomotion reward needs info['x_velocity'] from the env")
        return 1.0 if float(info["x_velocity"]) > 0.0 else 0.0


class SparseUprightReward(_RewardWrapper):
    """Pendulums (Fig. 5.10): +1 while the (upper) pole is upright within the env's limit."""

    def reward_of(self, obs: Any, terminated: bool, info: dict[str, Any]) -> float:  # noqa: D102
        if env_family(self.env) == "InvertedPendulumEnv":
            return 1.0 if pendulum_is_upright(float(obs[1])) else 0.0
        tip_height = float(self.env.unwrapped.data.site_xpos[0][2])  # type: ignore[attr-defined]
        return 1.0 if double_pendulum_is_upright(tip_height) else 0.0


def wrap_reward(env: gym.Env[Any, Any], variant: str) -> gym.Env[Any, Any]:
    """Apply a reward variant to ``env``.

    Raises:
        ValueError: if the variant is unknown or not defined for this environment family.
    """
    family = env_family(env)
    if variant == "default":
        return env
    if variant == "dense":
        if family != "InvertedPendulumEnv":
            raise ValueError(f"reward 'dense' is defined for InvertedPendulum only, not {family}")
        return DensePendulumReward(env)
    if variant == "sparse":
        if family in LOCOMOTION_FAMILIES:
            return SparseForwardReward(env)
        if family in PENDULUM_FAMILIES:
            return SparseUprightReward(env)
        supported = ", ".join(sorted(LOCOMOTION_FAMILIES | PENDULUM_FAMILIES))
        raise ValueError(f"reward 'sparse' is defined for {supported}; not for {family}")
    raise ValueError(f"unknown reward variant {variant!r}")
