"""``bench.twin_alignment`` on a tiny twin: a knowledge base of one entry, targets from its data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench.twin_alignment import measure_twin, reward_pair_states, twin_cases
from workers.core.reba.config import ReBAConfig
from workers.core.transfer import budget_for

pytestmark = pytest.mark.slow


def test_reward_pairs_of_unrelated_states_are_as_far_apart_as_random_ones() -> None:
    rng = np.random.default_rng(0)
    source, target = rng.normal(size=(3000, 4)), rng.normal(size=(1000, 4))
    rewards_x, rewards_y = rng.random(3000), rng.random(1000)
    unrelated = reward_pair_states(source, target, rewards_x, rewards_y)
    assert unrelated["distance_ratio"] == pytest.approx(1.0, abs=0.05)
    assert unrelated["identical"] == 0.0
    # Rewards that are a function of the state: matched pairs are near in that dimension.
    related = reward_pair_states(source, target, source[:, 0], target[:, 0])
    assert related["distance_ratio"] < unrelated["distance_ratio"] - 0.05


def test_targets_drawn_from_the_entry_are_its_own_rows(kb_path: Path) -> None:
    entry, task, targets = twin_cases(kb_path, None, 150)
    assert task.env_id == "InvertedPendulum-v5" and len(targets) == 3
    source = entry.dataset()
    for target in targets:
        assert len(target) == 150
        assert np.array_equal(target.bounds.obs.low, source.bounds.obs.low)
        rows = {tuple(row) for row in source.obs}
        assert all(tuple(row) in rows for row in target.obs)
    assert not np.array_equal(targets[0].obs, targets[1].obs)  # one draw per seed


def test_a_twin_is_measured_beside_its_references(kb_path: Path) -> None:
    budget = budget_for("smoke", "InvertedPendulumEnv")
    configs = {"informative": budget.reba_config(ReBAConfig.variant("informative"))}
    report = measure_twin("ip", kb_path, None, configs, 150, 1, budget, seeds=[0])
    (run,) = report["runs"]
    assert run["variant"] == "informative" and run["seed"] == 0
    assert {"collapse", "uniform", "identity"} <= set(run["reference_scores"])
    assert run["margin"] == pytest.approx(run["score"] - run["reference_scores"]["collapse"])
    assert set(run["states_vs_identity"]) == {"relative_sq_error", "mean_dim_correlation"}
    assert len(run["transferred_returns"]) == 1
    references = report["references"]
    # The targets are the entry's own rows: their nearest source state is themselves.
    assert references["nearest_source_states_seed0"]["relative_sq_error"] == 0.0
    assert all(
        len(references[k]) == 1
        for k in ("source_policy", "random", "constant", "nearest_source_policy")
    )
    summary = report["summary"]["informative"]
    assert summary["seeds"] == 1 and summary["score"] == [pytest.approx(run["score"]), 0.0]
