"""Task specifications: what the factory needs to build an environment."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, get_args

RewardVariant = Literal["default", "dense", "sparse"]
"""Which reward an environment gives: its own, the dense Eq. 5.13, or the sparse Fig. 5.10."""

REWARD_VARIANTS: tuple[str, ...] = get_args(RewardVariant)


@dataclass(frozen=True)
class TaskSpec:
    """A task's environment, as a researcher names it.

    Attributes:
        env_id: Any registered Gymnasium id (``"InvertedPendulum-v5"``, ``"CartPole-v1"``,
            ``"my_pkg/MyEnv-v0"``).
        env_kwargs: Keyword arguments passed to ``gymnasium.make``.
        reward: Reward variant; see :mod:`workers.core.envs.rewards`.
        discretize: ``None``, ``"seed"`` (Table 4.1's grids) or an explicit grid
            ``{"bins", "low", "high", "actions"}``; see :mod:`workers.core.envs.discretize`.
    """

    env_id: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    reward: RewardVariant = "default"
    discretize: str | dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.env_id, str) or not self.env_id:
            raise ValueError("env_id must be a non-empty string")
        if not isinstance(self.env_kwargs, dict):
            raise ValueError("env_kwargs must be a mapping of keyword arguments")
        if self.reward not in REWARD_VARIANTS:
            raise ValueError(
                f"reward must be one of {', '.join(REWARD_VARIANTS)}, not {self.reward!r}"
            )
        if self.discretize is not None and not isinstance(self.discretize, str | dict):
            raise ValueError("discretize must be null, 'seed' or a grid object")

    @classmethod
    def from_dict(cls, task: dict[str, Any]) -> TaskSpec:
        """A spec from a task's JSON (a service task or a sequence file; extra keys ignored)."""
        return cls(
            task["env_id"],
            task.get("env_kwargs") or {},
            task.get("reward") or "default",
            task.get("discretize"),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form, as recorded with every run."""
        recorded: dict[str, Any] = {
            "env_id": self.env_id,
            "env_kwargs": dict(self.env_kwargs),
            "reward": self.reward,
        }
        if self.discretize is not None:
            recorded["discretize"] = self.discretize
        return recorded
