"""The lifelong loop talks to the outside only through its ports, in a fixed order."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase, forgetting
from workers.core.knowledge.forgetting import evaluate_policy
from workers.core.lifelong import (
    LifelongSettings,
    LifelongTask,
    StepPorts,
    StepResult,
    TrainingRun,
    run_lifelong,
)
from workers.core.lifelong.folder import CallbackRecorder, FolderEntries

PENDULUM = LifelongTask("ip", TaskSpec("InvertedPendulum-v5", reward="dense"))
SAC_ONLY = LifelongSettings(method="sac", budget={"profile": "smoke"}, seeds=(0,), baseline=False)


@dataclass
class LoggingSink:
    """A sink that writes down every call, and can say some steps were done before."""

    done: set[int] = field(default_factory=set)
    calls: list[tuple[Any, ...]] = field(default_factory=list)
    stop_after: str | None = None
    """Ask the loop to stop once this call was made."""

    def recorder(self, run: TrainingRun) -> CallbackRecorder:
        self.calls.append(("recorder", run.position, run.role, run.method))
        return CallbackRecorder(run, None)

    def done_before(self, position: int) -> bool:
        return position in self.done

    def started(self, position: int, task: LifelongTask) -> None:
        self.calls.append(("started", position, task.name))

    def entering(self, position: int, phase: str) -> None:
        self.calls.append((phase, position))

    def measured(self, result: StepResult) -> None:
        assert result.entry_id is None and not result.forgetting
        self.calls.append(("measured", result.position))

    def finished(self, result: StepResult) -> None:
        self.calls.append(("finished", result.position, result.entry_id))

    def should_stop(self) -> bool:
        return self.stop_after is not None and any(c[0] == self.stop_after for c in self.calls)


def _run(tmp_path: Path, sink: LoggingSink, tasks: list[LifelongTask]) -> list[StepResult]:
    torch.set_num_threads(1)
    entries = FolderEntries(KnowledgeBase(tmp_path))
    return run_lifelong(tasks, SAC_ONLY, StepPorts(entries, entries, sink, sink.should_stop))


def test_each_step_calls_its_ports_in_order(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    evaluated: list[TaskSpec] = []

    def counted(policy: Any, task: TaskSpec, *args: Any) -> float:
        evaluated.append(task)
        return evaluate_policy(policy, task, *args)

    monkeypatch.setattr(forgetting, "evaluate_policy", counted)
    sink = LoggingSink()
    results = _run(tmp_path, sink, [PENDULUM, PENDULUM])
    first, second = (r.entry_id for r in results)
    assert sink.calls == [
        ("started", 0, "ip"), ("recorder", 0, "transfer", "sac"), ("measured", 0),
        ("consolidating", 0), ("evaluating", 0), ("finished", 0, first),
        ("started", 1, "ip"), ("recorder", 1, "transfer", "sac"), ("measured", 1),
        ("consolidating", 1), ("evaluating", 1), ("finished", 1, second),
    ]  # fmt: skip
    stored = KnowledgeBase(tmp_path).entries()
    assert [e.id for e in stored] == [first, second]
    assert [f.entry_id for f in results[1].forgetting] == [first, second]
    # Frozen entries are evaluated once per run. The two steps train seed 0 alike, so both
    # entries hold the same policy bytes: one evaluation for the three records, not three.
    assert len(evaluated) == 1
    assert results[1].forgetting[0] == results[0].forgetting[0]
    assert results[1].forgetting[1].current_return == results[0].forgetting[0].current_return
    # Each entry keeps a critic of its policy (what APGT reads of a source).
    assert all(e.critic() is not None for e in stored)


def test_steps_done_before_are_skipped(tmp_path: Path) -> None:
    sink = LoggingSink(done={0})
    results = _run(tmp_path, sink, [PENDULUM, PENDULUM])
    assert [r.position for r in results] == [1]
    assert [c for c in sink.calls if c[0] == "started"] == [("started", 1, "ip")]
    assert len(KnowledgeBase(tmp_path).entries()) == 1


@pytest.mark.parametrize("stop_after", ["finished", "measured"])
def test_a_stopped_loop_stores_nothing_more(tmp_path: Path, stop_after: str) -> None:
    sink = LoggingSink(stop_after=stop_after)
    results = _run(tmp_path, sink, [PENDULUM, PENDULUM])
    if stop_after == "finished":  # the first step ended; the second never starts
        assert [r.position for r in results] == [0]
        assert len(KnowledgeBase(tmp_path).entries()) == 1
    else:  # stopped while consolidating: the step is neither stored nor returned
        assert results == []
        assert KnowledgeBase(tmp_path).entries() == []
        assert not any(c[0] == "finished" for c in sink.calls)
    assert [c for c in sink.calls if c[0] == "started"] == [("started", 0, "ip")]
