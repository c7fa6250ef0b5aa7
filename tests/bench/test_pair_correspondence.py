"""The pairing bench's pieces on hand-made datasets with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from bench.pair_correspondence import (
    distance_ratio,
    nearest_both_ways,
    reward_windows,
    steps_in_episode,
)
from workers.core.dataset import Dataset


def dataset(obs: np.ndarray, rewards: np.ndarray, ends: list[int]) -> Dataset:
    n = len(rewards)
    terminated = np.zeros(n, dtype=bool)
    terminated[ends] = True
    return Dataset(
        obs=obs.astype(np.float32), actions=np.zeros((n, 1), np.float32),
        rewards=rewards.astype(np.float32), next_obs=obs.astype(np.float32),
        terminated=terminated, truncated=np.zeros(n, dtype=bool),
    )  # fmt: skip


def test_windows_stop_at_the_episode_end_and_repeat_its_last_reward() -> None:
    data = dataset(np.zeros((5, 1)), np.array([1.0, 2.0, 3.0, 10.0, 20.0]), ends=[2])
    windows = reward_windows(data, 3)
    assert windows[0].tolist() == [1.0, 2.0, 3.0]
    assert windows[1].tolist() == [2.0, 3.0, 3.0]  # episode 0 ends at row 2
    assert windows[3].tolist() == [10.0, 20.0, 20.0]  # the dataset ends at row 4
    assert steps_in_episode(data).tolist() == [0, 1, 2, 0, 1]


def test_the_identity_pairing_has_ratio_zero_and_random_pairs_about_one() -> None:
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(2_000, 4))
    data = dataset(obs, rng.normal(size=2_000), ends=[1_999])
    assert distance_ratio(data, data, nearest_both_ways(obs, obs)) == 0.0
    shuffled = (rng.permutation(2_000), rng.permutation(2_000))
    assert distance_ratio(data, data, shuffled) == pytest.approx(1.0, abs=0.05)


def test_pairs_by_a_state_dependent_reward_correspond_more_than_random_ones() -> None:
    """A reward that is one state variable makes reward pairs agree on that variable."""
    rng = np.random.default_rng(1)
    source_obs, target_obs = rng.normal(size=(3_000, 2)), rng.normal(size=(1_000, 2))
    source = dataset(source_obs, source_obs[:, 0], ends=[2_999])
    target = dataset(target_obs, target_obs[:, 0], ends=[999])
    ratio = distance_ratio(source, target, nearest_both_ways(source.rewards, target.rewards))
    assert 0.4 < ratio < 0.9  # one of two dimensions matched
