"""The ports of a ``sequence`` job: the service's knowledge base and step records over HTTP.

The worker drives a sequence: its one ``sequence`` job runs ``workers.core.lifelong``'s loop
with these ports, and the service stores what they send. Per step they fetch the entry list
once, PATCH the step once per state change (``running``, then ``consolidating`` with its
similarity and metrics, then ``succeeded`` with forgetting), post curves from a thread of
their own (``recording.CurveRecorder``), and upload the step's figures.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import asdict, replace
from typing import Any

from contract.specs import SequenceSpec, TaskRecord
from contract.worker import StepUpdate
from workers.client import ServiceError
from workers.core.knowledge import KnowledgeEntry
from workers.core.lifelong import Knowledge, LifelongTask, StepKind, StepResult, TrainingRun
from workers.core.transfer import TransferBudget
from workers.jobs.entries import consolidate, load_entry
from workers.jobs.fanout import FannedOutScoring
from workers.jobs.recording import CurveRecorder
from workers.jobs.runner import JobRun
from workers.reports.figures import ratio_bars, similarity_heatmap, step_learning_curves
from workers.reports.labels import entry_labels

log = logging.getLogger(__name__)


class TaskNames:
    """Tasks' names by id: the job's own tasks, else asked of the service once per task.

    An entry names its task in ``metadata.name`` when a sequence step stored it; one that a
    ``train`` job stored names none, and its task is looked up here (``GET /tasks/{id}``,
    once per task for the whole job).
    """

    def __init__(self, run: JobRun, known: Iterable[TaskRecord] = ()) -> None:
        self.run = run
        self._names: dict[int, str | None] = {t.id: t.name or t.env_id for t in known}

    def __call__(self, task_id: int) -> str | None:
        """The task's name (``None`` if the service cannot say)."""
        if task_id not in self._names:
            try:
                task = self.run.client.request("GET", f"/tasks/{task_id}")
                self._names[task_id] = task.get("name") or task.get("env_id")
            except ServiceError as exc:
                log.warning("task %s: no name for its entries' labels: %s", task_id, exc)
                self._names[task_id] = None
        return self._names[task_id]


class ServiceEntries:
    """The ports of a ``sequence`` job's knowledge base: entries over HTTP, by service id.

    The entry list is fetched once per step (``refresh`` at each step's start) and grows by
    the entry the step stores; bundles are downloaded into the worker's cache once.
    """

    def __init__(
        self, run: JobRun, knowledge_base_id: int, key_prefix: str, tasks: list[TaskRecord]
    ) -> None:
        self.run = run
        self.knowledge_base_id = knowledge_base_id
        self.key_prefix = key_prefix
        self.tasks = tasks
        self.task_names = TaskNames(run, tasks)
        self._records: list[dict[str, Any]] | None = None

    def refresh(self) -> None:
        """Fetch the list again at the next use (a new step)."""
        self._records = None

    def records(self) -> list[dict[str, Any]]:
        """The service's entry records, fetched once per step."""
        if self._records is None:
            self._records = self.run.client.entries(self.knowledge_base_id)
        return self._records

    def labels(self) -> dict[int, str]:
        """Every entry's label (its task's name, `` #id`` where names repeat), by service id.

        From this step's entry list (no request of its own, but for a task named nowhere
        else: ``TaskNames``).
        """
        return entry_labels(self.records(), self.task_names)

    def key(self, position: int) -> str:
        """The idempotency key of the entry step ``position`` stores."""
        return f"{self.key_prefix}:step-{position}"

    def stored(self, position: int) -> dict[str, Any] | None:
        """The entry step ``position`` stored in an earlier delivery, if any."""
        key = self.key(position)
        return next((e for e in self.records() if e["metadata"].get("key") == key), None)

    def entries(self, kind: StepKind | None = None) -> dict[str, KnowledgeEntry]:
        """The entries (``kind``: only that kind), by service id as text."""
        return {
            str(record["id"]): load_entry(self.run, record)
            for record in self.records()
            if kind is None or record["kind"] == kind
        }

    def scorer(self, run: TrainingRun, budget: TransferBudget) -> FannedOutScoring | None:
        """Child ``align`` jobs, one per entry, when the worker fans out."""
        if not self.run.settings.fan_out:
            return None
        to_service = {e.id: int(public) for public, e in self.entries("continuous").items()}
        return FannedOutScoring(
            self.run, self.tasks[run.position], self.knowledge_base_id, budget.to_dict(),
            to_service, f"step-{run.position}:transfer",
        )  # fmt: skip

    def store(self, knowledge: Knowledge, should_stop: Any = None) -> str:
        """Consolidate and register the step's entry; its service id as text."""
        metadata = dict(knowledge.metadata)
        if metadata.get("transferred_from") is not None:
            metadata["transferred_from"] = int(metadata["transferred_from"])
        task = self.tasks[knowledge.position]
        entry = consolidate(
            self.run, self.knowledge_base_id, replace(knowledge, metadata=metadata), task,
            self.key(knowledge.position),
        )  # fmt: skip
        self.records().append(entry)
        return str(entry["id"])


class ServiceSink:
    """Step states, curves and figures of a ``sequence`` job, sent to the service."""

    def __init__(
        self, run: JobRun, spec: SequenceSpec, entries: ServiceEntries, steps: list[dict[str, Any]]
    ) -> None:
        self.run = run
        self.spec = spec
        self.entries = entries
        self.sequence_id = spec.sequence_id
        self.tasks = spec.tasks
        self.steps = steps
        """The sequence's steps as the service had them when this delivery began."""
        self.entry_ids: dict[int, int] = {}
        """Position → the service id of the entry it stored (this delivery or an earlier)."""
        self._run_ids: dict[tuple[int, str], list[int]] = {}

    def recorder(self, run: TrainingRun) -> CurveRecorder:
        """One service run per seed, named ``step-<position>:<role>``."""
        n = len(self.tasks)
        low, high = ((run.position + share) / n for share in run.span)
        recorder = CurveRecorder(
            self.run, f"step-{run.position}:{run.role}", self.spec.seeds, run.total,
            {"method": run.method, "budget": run.budget,
             "task": self.tasks[run.position].model_dump()},
            (low, high), phase="sampling" if run.role == "transfer" else "baseline",
        )  # fmt: skip
        self._run_ids[(run.position, run.role)] = recorder.run_ids
        return recorder

    def done_before(self, position: int) -> bool:
        """Whether an earlier delivery finished the step (or stored its entry)."""
        self.entries.refresh()  # a new step: the entry list is fetched again, once
        step = self.steps[position]
        if step["status"] == "succeeded" and step["entry_id"]:
            self.entry_ids[position] = step["entry_id"]
            return True
        stored = self.entries.stored(position)
        if stored is None:
            return False
        self._patch(position, status="succeeded", entry_id=stored["id"])  # stored, not closed
        self.entry_ids[position] = stored["id"]
        self.steps[position] = {**step, "status": "succeeded", "entry_id": stored["id"]}
        return True

    def started(self, position: int, task: LifelongTask) -> None:
        """PATCH ``running``."""
        self._patch(position, status="running", job_id=self.run.id, phase="sampling")
        self.run.report(phase="sampling")  # building the env is the first thing a step does

    def entering(self, position: int, phase: str) -> None:
        """The job's phase (the heartbeat carries it; the step's PATCHes say the rest)."""
        self.run.report(phase=phase)

    def measured(self, result: StepResult) -> None:
        """PATCH ``consolidating`` with the similarity row, the source and the metrics."""
        update: dict[str, Any] = {"similarity": result.similarity, "phase": "consolidating"}
        if result.kind == "continuous":
            update["similarity_details"] = result.similarity_details
        if result.chosen is not None:
            update["source_entry_id"] = int(result.chosen)
        if "total_reward_ratio" in result.metrics:
            update["total_reward_ratio"] = result.metrics["total_reward_ratio"]
        self._patch(result.position, **update, metrics=self._metrics(result))

    def finished(self, result: StepResult) -> None:
        """Upload the figures, then PATCH ``succeeded`` with the forgetting records."""
        assert result.entry_id is not None
        self.entry_ids[result.position] = int(result.entry_id)
        metrics = self._metrics(result)
        metrics["forgetting"] = [
            {**asdict(r), "entry_id": int(r.entry_id), "change": r.change}
            for r in result.forgetting
        ]
        self.run.check()
        self.steps[result.position] = {
            **self.steps[result.position],
            "status": "succeeded",
            "similarity": result.similarity,
            "total_reward_ratio": result.metrics.get("total_reward_ratio"),
            "entry_id": int(result.entry_id),
        }
        self._publish_figures(result)
        self._patch(
            result.position, status="succeeded", phase="done", entry_id=int(result.entry_id),
            metrics=metrics,
        )  # fmt: skip

    def run_ids(self, position: int, role: str) -> list[int]:
        """The service runs of step ``position``'s ``transfer`` or ``baseline`` training."""
        return self._run_ids.get((position, role), [])

    def _metrics(self, result: StepResult) -> dict[str, Any]:
        metrics = {**result.metrics, "phases": result.phases}
        metrics["transfer_run_ids"] = self._run_ids.get((result.position, "transfer"), [])
        baseline = result.metrics.get("baseline") or {}
        if (result.position, "baseline") in self._run_ids:
            metrics["baseline_run_ids"] = self._run_ids[(result.position, "baseline")]
        elif baseline.get("source") == "transfer-run":  # the transfer run learned from scratch
            metrics["baseline_run_ids"] = metrics["transfer_run_ids"]
        elif baseline.get("source") == "reused":  # the runs of the step that trained it
            metrics["baseline_run_ids"] = list((baseline.get("origin") or {}).get("run_ids", []))
        return metrics

    def _patch(self, position: int, **fields: Any) -> None:
        self.run.check()  # a stopped job sends nothing more
        self.run.client.update_step(self.sequence_id, position, StepUpdate(**fields))

    def _label(self, position: int) -> str:
        task = self.tasks[position]
        return f"{position}: {task.name or task.env_id}"

    def _entry_names(self, done: list[dict[str, Any]], columns: list[int]) -> dict[int, str]:
        """The similarity heatmap's column labels, by entry id.

        An entry a step of this sequence stored has the step's label (``2: hopper``); any
        other (the knowledge base held it before this sequence) its task's name.
        """
        names = {s["entry_id"]: self._label(s["position"]) for s in done if s["entry_id"]}
        if any(c not in names for c in columns):
            names = {**self.entries.labels(), **names}
        return {c: names.get(c, f"entry {c}") for c in columns}

    def _publish_figures(self, result: StepResult) -> None:
        """The step's curves, and the sequence's heatmap and Eq. 6.1 bars so far.

        They are uploaded as ``figure`` artifacts; the API serves the newest of each name.
        """
        position = result.position
        work = self.run.scratch(f"figures-{position}")
        curves_png = work / f"curves-{position}.png"
        paths = {
            f"curves-{position}": step_learning_curves(
                result, self.spec.method, curves_png, self._label(position)
            )
        }
        done = [s for s in self.steps if s["position"] <= position and s["status"] == "succeeded"]
        columns = sorted({int(k) for s in done for k in (s.get("similarity") or {})})
        names = self._entry_names(done, columns)
        paths["similarity"] = similarity_heatmap(
            [self._label(s["position"]) for s in done],
            [names[c] for c in columns],
            [[(s.get("similarity") or {}).get(str(c)) for c in columns] for s in done],
            work / "similarity.png",
            f"sequence {self.sequence_id}: similarity",
        )
        paths["ratios"] = ratio_bars(
            [self._label(s["position"]) for s in done],
            [s.get("total_reward_ratio") for s in done],
            work / "ratios.png",
        )
        for name, path in paths.items():
            self.run.client.upload(
                path, "figure", f"sequence-{self.sequence_id}:figure-{name}:after-{position}",
                self.run.id, "image/png",
                {"figure": name, "sequence_id": self.sequence_id, "after_step": position},
            )  # fmt: skip
