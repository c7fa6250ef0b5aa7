"""How long a discrete task learns: the ``smoke``, ``cpu`` and ``paper`` profiles.

``paper`` is the seed's Section 4.3.1: 300,000 episodes, 10 greedy evaluation episodes every
100. Before the similarity is measured, the target learns from scratch for
``sampling_episodes`` (Section 4.1: "a partially learned Q function (from the target task)");
the seed does not say how long, so it is 10 % of the episodes here. The compiled kernels make
``paper`` about 5 to 80 s per seed on one core for the six tasks of Table 4.1; ``cpu`` keeps
the whole of Table 4.4 within minutes. A sequence budget names the profile for tasks of both
kinds; a discrete task's fields are overridden in its ``discrete`` object
(``{"profile": "cpu", "total_steps": 30000, "discrete": {"episodes": 50000}}``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from workers.core.tabular.qlearning import QLearningConfig

PROFILES = ("smoke", "cpu", "paper")


@dataclass(frozen=True)
class TabularBudget:
    """The episodes of one discrete task, and its Q-learning settings."""

    profile: str
    episodes: int
    """Training episodes in all (transfer runs count the sampling episodes too)."""
    sampling_episodes: int
    """Episodes learned from scratch before the similarity is measured."""
    eval_every: int
    """Training episodes between two evaluations (the seed: 100)."""
    eval_episodes: int
    """Greedy episodes per evaluation (the seed: 10)."""
    gamma: float = 0.99
    """Discount factor (the seed does not state one)."""

    def __post_init__(self) -> None:
        if not 0 <= self.sampling_episodes < self.episodes:
            raise ValueError("sampling_episodes must be in [0, episodes)")
        self.q_learning()  # the ranges of eval_every, eval_episodes and gamma

    def q_learning(self) -> QLearningConfig:
        """The Q-learning settings (the seed's schedules)."""
        return QLearningConfig(
            episodes=self.episodes,
            eval_every=self.eval_every,
            eval_episodes=self.eval_episodes,
            gamma=self.gamma,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return dataclasses.asdict(self)


_PROFILES: dict[str, dict[str, Any]] = {
    "smoke": {"episodes": 400, "sampling_episodes": 100, "eval_every": 50, "eval_episodes": 5},
    "cpu": {"episodes": 30_000, "sampling_episodes": 3_000, "eval_every": 100, "eval_episodes": 10},
    "paper": {
        "episodes": 300_000, "sampling_episodes": 30_000, "eval_every": 100, "eval_episodes": 10,
    },
}  # fmt: skip


def tabular_budget_for(budget: str | dict[str, Any]) -> TabularBudget:
    """A profile by name, or ``{"profile": name, "discrete": {<field>: value}, ...}``.

    The continuous budgets' fields (``total_steps``...) are ignored, so one sequence budget
    serves tasks of both kinds. Overriding ``episodes`` alone scales ``sampling_episodes``
    with it (10 %).

    Raises:
        ValueError: an unknown profile or field, or a value of the wrong type or range.
    """
    if isinstance(budget, str):
        budget = {"profile": budget}
    profile = budget.get("profile", "cpu")
    if profile not in _PROFILES:
        raise ValueError(f"unknown budget profile {profile!r}; use one of {', '.join(PROFILES)}")
    overrides = budget.get("discrete") or {}
    if not isinstance(overrides, dict):
        raise ValueError("budget.discrete must be an object")
    fields = {f.name for f in dataclasses.fields(TabularBudget)} - {"profile"}
    if unknown := set(overrides) - fields:
        raise ValueError(f"unknown budget.discrete fields: {', '.join(sorted(unknown))}")
    for name, value in overrides.items():
        wanted: type | tuple[type, ...] = (int, float) if name == "gamma" else int
        if isinstance(value, bool) or not isinstance(value, wanted):
            raise ValueError(f"budget.discrete.{name} must be a number, not {value!r}")
    values = {**_PROFILES[profile], **overrides}
    if "sampling_episodes" not in overrides and "episodes" in overrides:
        values["sampling_episodes"] = int(values["episodes"]) // 10
    return TabularBudget(profile=profile, **values)
