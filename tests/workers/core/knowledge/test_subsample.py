"""Bounded memory per entry: the reward-stratified subsample, and what entry.json records."""

from pathlib import Path

import numpy as np
import pytest

from workers.core.knowledge import KnowledgeBase
from workers.core.knowledge.subsample import MAX_TRANSITIONS, reward_stratified_rows
from workers.core.models import ModelConfig
from workers.core.sac import SACTrainer


def test_rows_are_distinct_ascending_and_all_when_there_are_few() -> None:
    rewards = np.random.default_rng(0).normal(size=1000)
    rows = reward_stratified_rows(rewards, 100)
    assert len(rows) == 100 and len(set(rows.tolist())) == 100
    assert (np.diff(rows) > 0).all()  # chronological order kept
    np.testing.assert_array_equal(reward_stratified_rows(rewards[:50], 100), np.arange(50))
    with pytest.raises(ValueError, match="at least one"):
        reward_stratified_rows(rewards, 0)


@pytest.mark.parametrize("m", [7, 100, 999])
def test_the_reward_distribution_is_kept_to_one_over_m(m: int) -> None:
    # A skewed, tied reward distribution, like a sparse-reward task's.
    rng = np.random.default_rng(m)
    rewards = np.where(rng.random(5000) < 0.3, 0.0, rng.exponential(2.0, 5000))
    kept = rewards[reward_stratified_rows(rewards, m)]
    grid = np.quantile(rewards, np.linspace(0, 1, 41))
    full_cdf = np.searchsorted(np.sort(rewards), grid, side="right") / len(rewards)
    kept_cdf = np.searchsorted(np.sort(kept), grid, side="right") / m
    assert np.abs(full_cdf - kept_cdf).max() <= 1.0 / m + 1.0 / len(rewards)


def test_a_random_subsample_is_no_closer_than_the_stratified_one() -> None:
    """The reference: a uniform random subsample of the same size keeps the CDF worse."""
    rewards = np.random.default_rng(3).normal(size=20_000)
    m = 200
    grid = np.sort(rewards)
    full_cdf = np.arange(1, len(grid) + 1) / len(grid)

    def gap(kept: np.ndarray) -> float:
        return float(
            np.abs(np.searchsorted(np.sort(kept), grid, side="right") / m - full_cdf).max()
        )

    stratified = gap(rewards[reward_stratified_rows(rewards, m)])
    randoms = [
        gap(rng.choice(rewards, m, replace=False)) for rng in map(np.random.default_rng, range(20))
    ]
    assert stratified < min(randoms)


def test_an_entry_over_the_bound_stores_its_subsample_and_says_so(
    tmp_path: Path, trained: SACTrainer
) -> None:
    dataset = trained.dataset(0)
    kb = KnowledgeBase(tmp_path)
    args = (dataset, trained.policy(0), trained.task, trained.env_info, 1.0, ModelConfig(epochs=2))
    entry = kb.add(*args, max_transitions=120)
    meta = entry.meta
    assert meta["n_transitions"] == 300 and meta["n_stored"] == 120
    assert meta["subsample"] == {"rule": "reward-stratified", "of": 300, "kept": 120}
    stored = entry.dataset()
    rows = reward_stratified_rows(dataset.rewards, 120)
    np.testing.assert_array_equal(stored.obs, dataset.obs[rows])
    np.testing.assert_array_equal(stored.next_obs, dataset.next_obs[rows])
    assert stored.bounds is not None and dataset.bounds is not None
    assert stored.bounds.to_dict() == dataset.bounds.to_dict()  # normalised as the whole was
    assert len(entry.prepared()) == 120
    files = [p for p in entry.directory.iterdir() if p.name != "entry.json"]
    assert meta["disk_bytes"] == sum(p.stat().st_size for p in files)
    data = entry.prepared()
    arrays = sum(a.nbytes for a in (data.obs, data.actions, data.rewards, data.next_obs))
    assert meta["memory_bytes"] > arrays

    whole = kb.add(*args)  # under MAX_TRANSITIONS: every transition
    assert MAX_TRANSITIONS > 300
    assert whole.meta["n_stored"] == 300 and whole.meta["subsample"] is None
    assert whole.meta["disk_bytes"] > meta["disk_bytes"]
    assert whole.meta["memory_bytes"] > meta["memory_bytes"]
