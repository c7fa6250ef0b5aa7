"""Where a step's scratch baseline comes from, and that every way gives the same curves."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.lifelong import LifelongSettings, LifelongTask, StepResult
from workers.core.lifelong import run_lifelong_in_folder as run_in_folder
from workers.core.lifelong.background import BaselineInBackground
from workers.core.lifelong.baseline import FolderBaselines
from workers.core.sac.events import EvaluationEvent, TrainingEvent
from workers.core.stopping import StoppedError
from workers.core.transfer import TransferRequest, budget_for, run_transfer
from workers.core.transfer.parallel import MIN_TARGET_ROWS

TASKS = [
    LifelongTask("ip", TaskSpec("InvertedPendulum-v5", reward="dense")),
    LifelongTask("idp", TaskSpec("InvertedDoublePendulum-v5")),
]
SMOKE = LifelongSettings(budget="smoke", seeds=(0, 1))
SMOKE_IP = budget_for("smoke", "InvertedPendulumEnv")


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


def _run(tmp_path: Path, name: str, settings: LifelongSettings, **kw: object) -> list[StepResult]:
    return run_in_folder(TASKS, KnowledgeBase(tmp_path / name), settings, **kw)  # type: ignore[arg-type]


def _sources(results: list[StepResult]) -> list[str]:
    return [r.metrics["baseline"]["source"] for r in results]


def test_a_concurrent_baseline_has_the_curves_of_one_trained_after_the_transfer(
    tmp_path: Path,
) -> None:
    after = _run(tmp_path, "after", dataclasses.replace(SMOKE, concurrent_baseline=False))
    beside = _run(tmp_path, "beside", dataclasses.replace(SMOKE, concurrent_baseline=True))
    assert _sources(after) == ["transfer-run", "trained"]
    assert _sources(beside) == ["transfer-run", "concurrent"]
    for one, other in zip(after, beside, strict=True):
        assert one.scratch_steps == other.scratch_steps == one.steps
        np.testing.assert_array_equal(one.scratch_curves, other.scratch_curves)
        np.testing.assert_array_equal(one.curves, other.curves)
        assert one.metrics["total_reward_ratio"] == other.metrics["total_reward_ratio"]
    assert beside[1].metrics["baseline"]["seconds"] > 0
    assert after[1].metrics["baseline"]["key"] == beside[1].metrics["baseline"]["key"]


def test_with_no_entry_the_transfer_run_is_the_baseline() -> None:
    """Algorithm 1 without a source is SAC on the same seeds: the very same curves."""
    budget = budget_for("smoke", "InvertedPendulumEnv")
    spec = TASKS[0].spec
    simknot = run_transfer(TransferRequest(spec, [], "simknot", budget, [0, 1]))
    sac = run_transfer(TransferRequest(spec, [], "sac", budget, [0, 1]))
    try:
        assert not simknot.transferred
        np.testing.assert_array_equal(
            simknot.trainer.curve.mean_returns(), sac.trainer.curve.mean_returns()
        )
    finally:
        simknot.trainer.close()
        sac.trainer.close()


def test_a_stored_baseline_is_reused_by_the_next_run_with_the_same_key(tmp_path: Path) -> None:
    store = FolderBaselines(tmp_path / "baselines")
    first = _run(tmp_path, "first", SMOKE, baselines=store)
    assert len(list((tmp_path / "baselines").glob("*.json"))) == 2  # both steps' keys
    again = _run(tmp_path, "again", SMOKE, baselines=store)
    assert _sources(again) == ["reused", "reused"]
    for trained, reused in zip(first, again, strict=True):
        np.testing.assert_array_equal(trained.scratch_curves, reused.scratch_curves)
        assert reused.metrics["baseline"]["seconds"] == 0
        assert reused.metrics["baseline"]["origin"]["task"] == trained.task.name
        assert trained.metrics["total_reward_ratio"] == reused.metrics["total_reward_ratio"]
    other_seeds = _run(tmp_path, "seeds", dataclasses.replace(SMOKE, seeds=(1, 0)), baselines=store)
    assert _sources(other_seeds) == ["transfer-run", "trained"]  # another key: trained again
    off = _run(tmp_path, "off", dataclasses.replace(SMOKE, reuse_baselines=False), baselines=store)
    assert _sources(off) == ["transfer-run", "trained"]


def test_a_background_baseline_sends_its_evaluations_and_curves() -> None:
    events: list[TrainingEvent] = []
    with BaselineInBackground(TASKS[0].spec, SMOKE_IP, (0, 1)) as background:
        steps, curves = background.wait(events.append)
    evaluations = [e for e in events if isinstance(e, EvaluationEvent)]
    assert [e.step for e in evaluations] == steps and curves.shape == (2, len(steps))
    np.testing.assert_allclose(curves, np.stack([e.returns.mean(axis=1) for e in evaluations]).T)


def test_a_stopped_background_baseline_raises_and_leaves_no_process() -> None:
    background = BaselineInBackground(TASKS[0].spec, SMOKE_IP, (0,))
    pid = background.child.process.pid
    with pytest.raises(StoppedError):
        background.wait(lambda event: None, should_stop=lambda: True)
    assert background.child.process.poll() is not None
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    background.close()  # twice is harmless


def test_a_failing_background_baseline_raises_its_error() -> None:
    broken = TaskSpec("InvertedPendulum-v5", {"no_such_kwarg": 1})
    with BaselineInBackground(broken, SMOKE_IP, (0,)) as background:  # noqa: SIM117
        with pytest.raises(RuntimeError, match="no_such_kwarg"):
            background.wait(lambda event: None)


def test_pairs_aligned_in_child_processes_score_as_aligned_here(tmp_path: Path) -> None:
    """``processes=2`` hands the (seed, entry) pairs to two children: the same numbers."""
    budget = {"profile": "smoke", "sampling_steps": MIN_TARGET_ROWS, "total_steps": 1500}
    settings = dataclasses.replace(SMOKE, budget=budget, baseline=False)
    tasks = [*TASKS, LifelongTask("ip-again", TASKS[0].spec)]
    here = run_in_folder(tasks, KnowledgeBase(tmp_path / "here"), settings, processes=1)
    apart = run_in_folder(tasks, KnowledgeBase(tmp_path / "apart"), settings, processes=2)
    assert len(apart[2].similarity) == 2  # two entries × two seeds: four pairs
    for one, other in zip(here, apart, strict=True):  # entry ids differ: "000-<random>"
        assert _by_position(one.similarity) == _by_position(other.similarity)
        assert _by_position(one.similarity_details) == _by_position(other.similarity_details)
        assert (one.chosen or "")[:3] == (other.chosen or "")[:3]
        np.testing.assert_array_equal(one.curves, other.curves)


def _by_position(row: dict[str, object]) -> dict[str, object]:
    return {entry_id[:3]: value for entry_id, value in row.items()}


def test_a_failing_child_pair_raises_its_error(tmp_path: Path) -> None:
    from workers.core.knowledge import KnowledgeEntry
    from workers.core.transfer.parallel import ScoringInProcesses
    from workers.core.transfer.simknot import ScoringRequest

    gone = KnowledgeEntry(tmp_path / "gone")  # no files: loading it fails in the child
    broken = ScoringRequest([gone], [], [], [], [0, 1], None, SMOKE_IP)  # type: ignore[arg-type]
    with pytest.raises(RuntimeError, match="failed"):
        ScoringInProcesses(2)(broken, lambda *a: None, lambda: False)


PARENT = """
import sys, time
from workers.core.envs import TaskSpec
from workers.core.lifelong.background import BaselineInBackground
from workers.core.transfer import budget_for

budget = budget_for({"profile": "smoke", "total_steps": 100_000}, "InvertedPendulumEnv")
background = BaselineInBackground(TaskSpec("InvertedPendulum-v5"), budget, (0,))
print(background.child.process.pid, flush=True)
time.sleep(600)
"""


def test_a_background_baseline_ends_when_its_parent_is_killed() -> None:
    """A worker killed mid-step (SIGKILL: no cleanup) leaves no baseline training alone."""
    import signal
    import subprocess
    import sys
    import time

    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout is not None
        child = int(parent.stdout.readline())
        time.sleep(3.0)  # the child is training by now
        os.kill(child, 0)  # alive
        parent.send_signal(signal.SIGKILL)
        parent.wait(10)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                return  # gone (reaped by init once it exited)
            try:
                with open(f"/proc/{child}/stat") as stat:
                    if stat.read().split()[2] == "Z":
                        return  # exited; a zombie until init reaps it
            except FileNotFoundError:
                return
            time.sleep(0.5)
        pytest.fail("the baseline's process outlived its killed parent by a minute")
    finally:
        parent.kill()
