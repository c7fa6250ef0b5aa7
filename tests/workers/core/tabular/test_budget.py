"""Discrete budgets: the smoke, cpu and paper profiles and their overrides."""

from typing import Any

import pytest

from workers.core.tabular.budget import PROFILES, TabularBudget, tabular_budget_for
from workers.core.tabular.qlearning import QLearningConfig


@pytest.mark.parametrize(
    ("profile", "episodes", "sampling", "eval_every", "eval_episodes"),
    [
        ("smoke", 400, 100, 50, 5),
        ("cpu", 30_000, 3_000, 100, 10),
        ("paper", 300_000, 30_000, 100, 10),  # seed Section 4.3.1
    ],
)
def test_profiles(
    profile: str, episodes: int, sampling: int, eval_every: int, eval_episodes: int
) -> None:
    for budget in (tabular_budget_for(profile), tabular_budget_for({"profile": profile})):
        assert budget == TabularBudget(profile, episodes, sampling, eval_every, eval_episodes)
        assert budget.gamma == 0.99
        assert budget.to_dict() == {
            "profile": profile,
            "episodes": episodes,
            "sampling_episodes": sampling,
            "eval_every": eval_every,
            "eval_episodes": eval_episodes,
            "gamma": 0.99,
        }
    assert PROFILES == ("smoke", "cpu", "paper")


def test_the_default_profile_is_cpu() -> None:
    assert tabular_budget_for({}) == tabular_budget_for("cpu")


def test_q_learning_settings_follow_the_budget_with_the_seeds_schedules() -> None:
    config = tabular_budget_for({"profile": "smoke", "discrete": {"gamma": 0.9}}).q_learning()
    assert config == QLearningConfig(episodes=400, eval_every=50, eval_episodes=5, gamma=0.9)
    assert config.learning_rate == (0.95, 0.01) and config.transfer_epsilon == (0.25, 0.01)


def test_overriding_episodes_scales_sampling_to_ten_percent() -> None:
    budget = tabular_budget_for({"profile": "cpu", "discrete": {"episodes": 5000}})
    assert (budget.episodes, budget.sampling_episodes) == (5000, 500)
    assert (budget.eval_every, budget.eval_episodes) == (100, 10)
    assert tabular_budget_for({"discrete": {"episodes": 5}}).sampling_episodes == 0


def test_an_explicit_sampling_override_is_kept() -> None:
    budget = tabular_budget_for(
        {"profile": "paper", "discrete": {"episodes": 5000, "sampling_episodes": 1234}}
    )
    assert (budget.episodes, budget.sampling_episodes) == (5000, 1234)
    alone = tabular_budget_for({"profile": "cpu", "discrete": {"sampling_episodes": 0}})
    assert (alone.episodes, alone.sampling_episodes) == (30_000, 0)


def test_other_overrides_and_an_integer_gamma() -> None:
    budget = tabular_budget_for(
        {"profile": "smoke", "discrete": {"eval_every": 20, "eval_episodes": 3, "gamma": 1}}
    )
    assert (budget.eval_every, budget.eval_episodes, budget.gamma) == (20, 3, 1)


def test_continuous_only_fields_are_ignored() -> None:
    budget = tabular_budget_for(
        {
            "profile": "smoke",
            "total_steps": 30_000,
            "eval_every": 1000,
            "sac": {"batch_size": 64},
            "discrete": {"episodes": 600},
        }
    )
    assert budget == TabularBudget("smoke", 600, 60, 50, 5)


@pytest.mark.parametrize(
    ("budget", "message"),
    [
        ("huge", "unknown budget profile 'huge'"),
        ({"profile": "fast"}, "unknown budget profile"),
        ({"discrete": {"episode": 10}}, "unknown budget.discrete fields: episode"),
        ({"discrete": {"profile": "paper"}}, "unknown budget.discrete fields: profile"),
        ({"discrete": [1, 2]}, "budget.discrete must be an object"),
        ({"discrete": {"episodes": "5000"}}, "budget.discrete.episodes must be a number"),
        ({"discrete": {"episodes": 5000.0}}, "budget.discrete.episodes must be a number"),
        ({"discrete": {"eval_every": True}}, "budget.discrete.eval_every must be a number"),
        ({"discrete": {"gamma": "0.9"}}, "budget.discrete.gamma must be a number"),
        ({"discrete": {"gamma": None}}, "budget.discrete.gamma must be a number"),
        ({"discrete": {"episodes": 0}}, "sampling_episodes"),
        ({"discrete": {"episodes": 100, "sampling_episodes": 100}}, "sampling_episodes"),
        ({"discrete": {"sampling_episodes": -1}}, "sampling_episodes"),
        ({"discrete": {"eval_every": 0}}, "eval_every"),
        ({"discrete": {"eval_episodes": 0}}, "eval_episodes"),
        ({"discrete": {"gamma": 1.5}}, "gamma must be in"),
    ],
)
def test_bad_budgets_are_value_errors(budget: str | dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        tabular_budget_for(budget)
