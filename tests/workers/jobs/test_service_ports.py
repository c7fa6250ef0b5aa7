"""The ``sequence`` job's sink: one PATCH per step state, each a ``contract.worker.StepUpdate``."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contract.specs import SequenceSpec
from contract.worker import StepUpdate
from workers.core.envs import TaskSpec
from workers.core.knowledge.forgetting import ForgettingRecord
from workers.core.lifelong import LifelongTask, StepResult
from workers.jobs import service_ports
from workers.jobs.runner import JobRun
from workers.jobs.service_ports import ServiceEntries, ServiceSink
from workers.reports.figures import similarity_heatmap
from workers.settings import WorkerSettings

TASK = {"id": 7, "name": "ip", "env_id": "InvertedPendulum-v5", "reward": "dense"}


class RecordingClient:
    """Stands in for the HTTP client: keeps the step PATCHes and uploads it is asked for."""

    def __init__(self) -> None:
        self.patches: list[tuple[int, dict[str, Any]]] = []
        self.uploads: list[str] = []

    def update_step(self, sequence_id: int, position: int, update: StepUpdate) -> None:
        self.patches.append((position, update.model_dump(mode="json", exclude_unset=True)))

    def upload(self, path: Path, kind: str, key: str, *args: Any) -> int:
        assert path.stat().st_size > 0
        self.uploads.append(key)
        return len(self.uploads)

    def entries(self, knowledge_base_id: int) -> list[dict[str, Any]]:
        return []


class ReusedKnowledgeBase(RecordingClient):
    """A knowledge base an earlier sequence filled: entry 5 (its step named ``hopper``) and
    entry 6 (a ``train`` job's, of task 8); the entry list and the tasks asked are counted."""

    def __init__(self) -> None:
        super().__init__()
        self.listed = 0
        self.tasks_asked: list[str] = []

    def entries(self, knowledge_base_id: int) -> list[dict[str, Any]]:
        self.listed += 1
        return [
            {"id": 5, "task_id": 4, "kind": "continuous", "metadata": {"name": "hopper"}},
            {"id": 6, "task_id": 8, "kind": "continuous", "metadata": {"seed": 0}},
        ]

    def request(self, method: str, path: str, **kwargs: Any) -> dict[str, Any]:
        self.tasks_asked.append(path)
        return {"id": 8, "name": "Walker2d-v5", "env_id": "Walker2d-v5"}


def _sink(
    tmp_path: Path, client: RecordingClient | None = None
) -> tuple[ServiceSink, RecordingClient]:
    spec = SequenceSpec(sequence_id=3, knowledge_base_id=1, tasks=[TASK, TASK], seeds=[0, 1])
    client = client or RecordingClient()
    job = {"id": 11, "kind": "sequence", "spec": spec.model_dump(mode="json")}
    run = JobRun(job, 1, client, WorkerSettings(data_dir=tmp_path), "w")  # type: ignore[arg-type]
    steps = [{"position": p, "status": "queued", "entry_id": None} for p in (0, 1)]
    entries = ServiceEntries(run, 1, "sequence-3", spec.tasks)
    return ServiceSink(run, spec, entries, steps), client


def _result(position: int) -> StepResult:
    task = LifelongTask("ip", TaskSpec("InvertedPendulum-v5", reward="dense"))
    curves = np.array([[1.0, 2.0, 3.0], [1.5, 2.5, 2.0]])
    phases = [{"name": "training", "start_step": 0, "end_step": 200}]
    metrics = {"total_reward": 4.0, "transferred": True, "guard": None, "total_reward_ratio": 0.1}
    details = {"5": {"seeds": 2, "score_std": 0.01, "reference_scores": {"collapse": 0.7},
                     "margin": 0.1, "diagnostics": None, "collapsed": False}}  # fmt: skip
    return StepResult(
        position, task, "continuous", {"5": 0.8}, details, "5", [0, 100, 200], curves,
        [0, 100, 200], curves - 0.5, phases, metrics, 2, entry_id="9",
        forgetting=[ForgettingRecord("5", 1.0, 0.5), ForgettingRecord("9", 3.0, 3.0)],
    )  # fmt: skip


def test_a_step_sends_one_valid_patch_per_state(tmp_path: Path) -> None:
    sink, client = _sink(tmp_path)
    assert not sink.done_before(0)
    sink.started(0, _result(0).task)
    sink.measured(_result(0))
    sink.finished(_result(0))
    states = [fields.get("status") or fields.get("phase") for _, fields in client.patches]
    assert states == ["running", "consolidating", "succeeded"]
    for _, fields in client.patches:
        assert (
            StepUpdate.model_validate(fields).model_dump(mode="json", exclude_unset=True) == fields
        )
    measured, finished = client.patches[1][1], client.patches[2][1]
    assert measured["similarity"] == {"5": 0.8} and measured["source_entry_id"] == 5
    assert measured["total_reward_ratio"] == 0.1 and "5" in measured["similarity_details"]
    assert finished["entry_id"] == 9 and sink.entry_ids == {0: 9}
    assert [f["entry_id"] for f in finished["metrics"]["forgetting"]] == [5, 9]
    assert {"phases", "transfer_run_ids", "total_reward"} <= set(finished["metrics"])
    names = [key.split(":")[1] for key in client.uploads]
    assert names == ["figure-curves-0", "figure-similarity", "figure-ratios"]


def test_a_step_that_succeeded_before_is_skipped_without_a_patch(tmp_path: Path) -> None:
    sink, client = _sink(tmp_path)
    sink.steps[0] = {"position": 0, "status": "succeeded", "entry_id": 4}
    assert sink.done_before(0) and sink.entry_ids == {0: 4}
    assert client.patches == []


def test_entries_from_before_the_sequence_are_labelled_by_task_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    drawn: dict[str, Any] = {}

    def heatmap(rows: list[str], columns: list[str], *args: Any) -> Path:
        drawn.update(rows=rows, columns=columns)
        return similarity_heatmap(rows, columns, *args)

    monkeypatch.setattr(service_ports, "similarity_heatmap", heatmap)
    client = ReusedKnowledgeBase()
    sink, _ = _sink(tmp_path, client)
    result = dataclasses.replace(_result(0), similarity={"5": 0.8, "6": 0.4})
    assert not sink.done_before(0)
    sink.started(0, result.task)
    sink.measured(result)
    sink.finished(result)
    assert drawn == {"rows": ["0: ip"], "columns": ["hopper", "Walker2d-v5"]}
    assert client.listed == 1  # the step's one entry list: no request of the figures' own
    assert client.tasks_asked == ["/tasks/8"]  # the train job's entry names no task
