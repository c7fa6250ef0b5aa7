import numpy as np

from workers.core.envs import TaskSpec
from workers.core.transfer.skill_ratio import policy_returns, skill_ratio


def test_the_ratio_is_zero_at_random_and_one_at_the_source() -> None:
    assert skill_ratio([5.0], [5.0], [15.0]).ratio == 0.0
    assert skill_ratio([15.0, 15.0], [4.0, 6.0], [15.0]).ratio == 1.0
    assert skill_ratio([1.0], [5.0], [5.0]).ratio is None  # the source is no better
    assert skill_ratio([10.0], [5.0], [15.0]).to_dict()["ratio"] == 0.5


def test_policy_returns_are_seeded_and_use_the_policy() -> None:
    task = TaskSpec("InvertedPendulum-v5")
    random_returns = policy_returns(task, None, 3, seed=0)
    assert random_returns == policy_returns(task, None, 3, seed=0)

    def balance(obs: np.ndarray) -> np.ndarray:
        return np.clip(10.0 * obs[:, 1:2] + 1.0 * obs[:, 3:4], -3, 3)  # push toward the lean

    assert np.mean(policy_returns(task, balance, 3, seed=0)) > 3 * np.mean(random_returns)


def test_episodes_cut_at_a_window_and_the_source_scaled_to_it() -> None:
    from workers.core.transfer.skill_ratio import measure_skill_ratio, window_source_return

    task = TaskSpec("InvertedPendulum-v5")

    def balance(obs: np.ndarray) -> np.ndarray:
        return np.clip(10.0 * obs[:, 1:2] + 1.0 * obs[:, 3:4], -3, 3)

    assert max(policy_returns(task, balance, 2, seed=0, max_steps=40)) <= 40
    assert window_source_return(1000.0, 250, 1000) == 250.0
    assert window_source_return(1000.0, 2000, 1000) == 1000.0
    measured = measure_skill_ratio(task, balance, 1000.0, 2, seed=0)
    assert measured.random < measured.mapped and measured.source == 1000.0
