"""The lifelong loop with discrete tasks: Chapter 4 steps over a growing knowledge base."""

import json
import math
from pathlib import Path

import pytest
import torch

from workers.core.envs import TaskSpec, is_discrete_task
from workers.core.knowledge import KnowledgeBase
from workers.core.lifelong import (
    LifelongSettings,
    LifelongTask,
    run_lifelong_in_folder,
    sequence_summary,
    step_summary,
)

LAKE = TaskSpec("FrozenLake-v1", {"is_slippery": False})
CAR = TaskSpec("MountainCar-v0", discretize="seed")
PENDULUM = TaskSpec("InvertedPendulum-v5", reward="dense")
SEEDS = (0, 1)
SMOKE = LifelongSettings(budget={"profile": "smoke"}, seeds=SEEDS)


def test_is_discrete_follows_the_spaces() -> None:
    assert is_discrete_task(LAKE) and is_discrete_task(CAR)
    assert not is_discrete_task(TaskSpec("MountainCar-v0"))  # Box observations
    assert not is_discrete_task(PENDULUM)


def _finite_or_none(value: object) -> bool:
    return value is None or (isinstance(value, float | int) and math.isfinite(value))


# Identical MountainCar curves (all -200) make Table 5.1's t-tests degenerate.
@pytest.mark.filterwarnings("ignore:Precision loss occurred in moment calculation")
def test_a_discrete_sequence_grows_the_knowledge_base(tmp_path: Path) -> None:
    kb = KnowledgeBase(tmp_path)
    tasks = [
        LifelongTask("lake", LAKE),
        LifelongTask("car", CAR),
        LifelongTask("lake-again", LAKE),
    ]
    seen: list[int] = []
    results = run_lifelong_in_folder(tasks, kb, SMOKE, on_step=lambda r: seen.append(r.position))
    assert seen == [0, 1, 2] and [r.position for r in results] == [0, 1, 2]
    entries = kb.entries()
    assert [e.kind for e in entries] == ["discrete"] * 3
    assert [r.entry_id for r in results] == [e.id for e in entries]
    assert [e.q_table().shape for e in entries] == [(16, 4), (400, 3), (16, 4)]
    assert all(e.meta["n_transitions"] > 0 for e in entries)
    assert entries[1].meta["name"] == "car" and entries[1].meta["task"]["discretize"] == "seed"

    first, second, third = results
    assert first.similarity == {} and first.chosen is None
    assert not first.metrics["transferred"]
    assert [p["name"] for p in first.phases] == ["training"]
    assert set(second.similarity) == {entries[0].id}
    assert set(third.similarity) == {entries[0].id, entries[1].id}
    assert third.chosen in {entries[0].id, entries[1].id}
    assert third.metrics["transferred"]
    assert set(third.metrics["value_similarity"]) == {entries[0].id, entries[1].id}
    phases = [(p["name"], p["start_episode"], p["end_episode"]) for p in third.phases]
    assert phases == [("sampling", 0, 100), ("similarity", 100, 100), ("training", 100, 400)]

    for result in results:
        assert result.kind == "discrete"
        assert result.steps == list(range(0, 401, 50))  # training episodes
        assert result.curves.shape == (2, 9)
        assert result.scratch_curves is not None and result.scratch_curves.shape == (2, 9)
        assert all(math.isfinite(v) for v in result.similarity.values())
        metrics = result.metrics
        for key in ("jumpstart", "asymptotic_return", "total_reward", "scratch_total_reward"):
            assert math.isfinite(metrics[key]), key
        assert _finite_or_none(metrics["total_reward_ratio"])
        assert _finite_or_none(metrics["transfer_ratio"])
        assert isinstance(metrics["significant_periods"], list)
        records = result.forgetting
        assert [r.entry_id for r in records] == [e.id for e in entries[: result.position + 1]]
        assert all(math.isfinite(r.current_return) for r in records)
        json.dumps(step_summary(result))  # plain JSON
    # MountainCar pays -1 per step for at most 200 steps
    assert -200 <= results[1].forgetting[1].current_return < 0
    summary = sequence_summary(results)
    assert len(summary["steps"]) == 3 and summary["steps"][2]["kind"] == "discrete"
    assert _finite_or_none(summary["total_reward_ratio_sum"])


def test_continuous_and_discrete_steps_only_see_entries_of_their_own_kind(
    tmp_path: Path,
) -> None:
    torch.set_num_threads(1)
    kb = KnowledgeBase(tmp_path)
    tasks = [
        LifelongTask("lake", LAKE),
        LifelongTask("ip-dense", PENDULUM),
        LifelongTask("lake-again", LAKE),
    ]
    lake, pendulum, again = run_lifelong_in_folder(tasks, kb, SMOKE)
    entries = kb.entries()
    assert [e.kind for e in entries] == ["discrete", "continuous", "discrete"]
    assert (lake.kind, pendulum.kind, again.kind) == ("discrete", "continuous", "discrete")
    # The continuous step ignores the discrete entry: it learns as from an empty base.
    assert pendulum.similarity == {} and pendulum.chosen is None
    assert not pendulum.metrics["transferred"]
    assert math.isfinite(pendulum.metrics["total_reward"])
    # ... and the discrete one ignores the continuous entry.
    assert set(again.similarity) == {entries[0].id}
    assert again.chosen == entries[0].id
    assert [r.entry_id for r in pendulum.forgetting] == [entries[0].id, entries[1].id]
    assert [r.entry_id for r in again.forgetting] == [e.id for e in entries]
    assert all(math.isfinite(r.current_return) for r in again.forgetting)
