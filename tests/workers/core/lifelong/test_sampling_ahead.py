"""Work started ahead of a step (its sampling phase, its baseline): the same step, to the bit."""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.lifelong import LifelongSettings, LifelongTask
from workers.core.lifelong import run_lifelong_in_folder as run_in_folder
from workers.core.lifelong.ahead import (
    SamplingAhead,
    plan_baseline_lane,
    samples_ahead,
    train_sampling_phase,
)
from workers.core.lifelong.baseline import FolderBaselines
from workers.core.sac.events import TrainingEvent
from workers.core.stopping import StoppedError
from workers.core.transfer import TransferRequest, budget_for, run_transfer

TASKS = [
    LifelongTask("ip", TaskSpec("InvertedPendulum-v5", reward="dense")),
    LifelongTask("idp", TaskSpec("InvertedDoublePendulum-v5")),
    LifelongTask("ip-again", TaskSpec("InvertedPendulum-v5", reward="dense")),
]
BUDGET = {"profile": "smoke", "sampling_steps": 400, "total_steps": 900}
SMOKE = LifelongSettings(budget=BUDGET, seeds=(0, 1))
IP_BUDGET = budget_for(BUDGET, "InvertedPendulumEnv")


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


def test_a_sequence_sampled_and_baselined_ahead_computes_what_it_computes_without(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    temporary = tmp_path / "tmp"  # this test's own, so other tests' folders never show here
    temporary.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temporary))
    nothing_ahead = dataclasses.replace(SMOKE, sample_ahead=False, concurrent_baseline=False)
    here = run_in_folder(TASKS, KnowledgeBase(tmp_path / "here"), nothing_ahead, baselines=None)
    everything = dataclasses.replace(SMOKE, sample_ahead=True, concurrent_baseline=True)
    ahead = run_in_folder(TASKS, KnowledgeBase(tmp_path / "ahead"), everything, baselines=None)
    assert not list(temporary.iterdir())  # the sequence removed its shared phases and checkpoints
    # Which side trained a shared phase depends on timing; the numbers do not (below).
    assert all(isinstance(r.metrics["baseline"]["sampling_shared"], bool) for r in ahead)
    assert [r.metrics["sampled_by_lane"] for r in here] == [False, False, False]
    assert [r.metrics["sampled_ahead"] for r in here] == [False, False, False]
    assert [r.metrics["sampled_ahead"] for r in ahead] == [False, True, True]
    assert [r.metrics["baseline"]["source"] for r in here] == ["transfer-run", "trained", "trained"]
    assert [(r.metrics["baseline"]["source"], r.metrics["baseline"]["ahead"]) for r in ahead] == [
        ("transfer-run", False), ("concurrent", True), ("concurrent", True)
    ]  # fmt: skip
    for one, other in zip(here, ahead, strict=True):
        assert one.steps == other.steps
        np.testing.assert_array_equal(one.curves, other.curves)
        np.testing.assert_array_equal(one.scratch_curves, other.scratch_curves)
        assert _by_position(one.similarity) == _by_position(other.similarity)
        assert _by_position(one.similarity_details) == _by_position(other.similarity_details)
        assert (one.chosen or "")[:3] == (other.chosen or "")[:3]
        assert [(p["name"], p["start_step"], p["end_step"], p["updates"]) for p in one.phases] == [
            (p["name"], p["start_step"], p["end_step"], p["updates"]) for p in other.phases
        ]
        assert one.metrics["skill_check"] == other.metrics["skill_check"]
    assert ahead[1].similarity  # the steps sampled ahead did align against the entries


def _by_position(row: dict[str, object]) -> dict[str, object]:
    return {entry_id[:3]: value for entry_id, value in row.items()}


def test_a_phase_taken_from_the_process_is_the_phase_trained_here() -> None:
    config = IP_BUDGET.sac_config()
    here = train_sampling_phase(TASKS[0].spec, IP_BUDGET, (3, 4), config)
    with SamplingAhead(TASKS[0].spec, IP_BUDGET, (3, 4), config) as ahead:
        taken = ahead.take()
    folder = ahead.folder
    assert here is not None and not folder.exists()  # the checkpoint is gone once taken
    assert taken.trainer.num_steps == here.trainer.num_steps == IP_BUDGET.sampling_steps
    assert taken.phase.updates == here.phase.updates
    assert _plain(taken.events) == _plain(here.events)
    np.testing.assert_array_equal(taken.trainer.dataset(1).obs, here.trainer.dataset(1).obs)
    for mine, theirs in zip(here.trainer.agent.state_dict()["actor"],
                            taken.trainer.agent.state_dict()["actor"], strict=True):  # fmt: skip
        assert torch.equal(mine, theirs)


def _plain(events: list[TrainingEvent]) -> list[tuple[object, ...]]:
    """Events with their arrays as lists, to compare with ``==``."""
    return [
        (type(e).__name__, *(f.tolist() if isinstance(f, np.ndarray) else f for f in e))
        for e in events
    ]


def test_a_run_refuses_a_sampled_start_of_another_task_or_seeds() -> None:
    sampled = train_sampling_phase(TASKS[0].spec, IP_BUDGET, (0,), IP_BUDGET.sac_config())
    assert sampled is not None
    with pytest.raises(ValueError, match="not this run's sampling phase"):
        run_transfer(TransferRequest(TASKS[0].spec, [], "sac", IP_BUDGET, (1,), sampled=sampled))


def test_a_stopped_sampling_ahead_raises_and_leaves_no_process_or_folder() -> None:
    ahead = SamplingAhead(TASKS[0].spec, IP_BUDGET, (0,), IP_BUDGET.sac_config())
    pid, folder = ahead.child.process.pid, ahead.folder
    with pytest.raises(StoppedError):
        ahead.take(should_stop=lambda: True)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert not folder.exists()
    ahead.close()  # twice is harmless


def test_a_failing_sampling_ahead_raises_its_error() -> None:
    broken = TaskSpec("InvertedPendulum-v5", {"no_such_kwarg": 1})
    with SamplingAhead(broken, IP_BUDGET, (0,), IP_BUDGET.sac_config()) as ahead:  # noqa: SIM117
        with pytest.raises(RuntimeError, match="no_such_kwarg"):
            ahead.take()


def test_sampling_ahead_is_automatic_with_a_spare_core_and_a_long_enough_phase() -> None:
    cpu = budget_for("cpu", "Walker2dEnv")
    assert samples_ahead(None, cpu, spare_cores=1)
    assert not samples_ahead(None, cpu, spare_cores=0)
    assert not samples_ahead(None, budget_for("smoke", "Walker2dEnv"), spare_cores=1)
    assert samples_ahead(True, budget_for("smoke", "Walker2dEnv"), spare_cores=0)
    assert not samples_ahead(False, cpu, spare_cores=1)


def test_the_lane_plans_the_baselines_steps_would_train_beside_their_transfer_runs(
    tmp_path: Path,
) -> None:
    tasks = [*TASKS, LifelongTask("lake", TaskSpec("FrozenLake-v1"))]  # a discrete step: none
    beside = dataclasses.replace(SMOKE, concurrent_baseline=True)
    jobs, positions = plan_baseline_lane(tasks, beside, lambda: False, None, lambda position: False)
    assert positions == {1: 0, 2: 1}  # step 0 learns from scratch: its transfer run is its own
    assert [job[0] for job in jobs] == [TASKS[1].spec, TASKS[2].spec]
    _, positions = plan_baseline_lane(tasks, beside, lambda: True, None, lambda position: False)
    assert positions == {0: 0, 1: 1, 2: 2}  # entries already: every step trains one
    _, positions = plan_baseline_lane(tasks, beside, lambda: True, None, lambda p: p == 1)
    assert positions == {0: 0, 2: 1}  # a step done before (a redelivered job) needs none
    store = FolderBaselines(tmp_path / "baselines")
    _, positions = plan_baseline_lane(tasks, beside, lambda: True, store, lambda position: False)
    assert positions == {0: 0, 1: 1}  # step 2 reuses what step 0 trains (same key)
    _, positions = plan_baseline_lane(tasks, beside, lambda: False, store, lambda position: False)
    assert positions == {1: 0}  # step 2 reuses step 0's, which is its transfer run, kept
    broken = [LifelongTask("bad", TaskSpec("InvertedPendulum-v5", {"no_such_kwarg": 1})), *tasks]
    _, positions = plan_baseline_lane(broken, beside, lambda: True, None, lambda position: False)
    assert positions == {1: 0, 2: 1, 3: 2}  # the step that cannot be built fails on its own
    _, positions = plan_baseline_lane(
        tasks,
        dataclasses.replace(beside, concurrent_baseline=False),
        _never,
        None,
        _never,
    )
    assert positions == {}
    _, positions = plan_baseline_lane(
        tasks, dataclasses.replace(beside, method="sac"), lambda: True, None, lambda p: False
    )
    assert positions == {}  # sac is its own baseline


def _never(*args: object) -> bool:
    """A port a plan with nothing to train must not ask (no listing of the service's)."""
    raise AssertionError("asked")
