"""A sequence into the tracker a researcher already uses: MLflow or TensorBoard.

Both read a :class:`~simknot.records.SequenceRecord`, so a sequence of the service and an
offline ``simknot lifelong`` folder export the same way (``simknot export``).

**MLflow** (:func:`to_mlflow`): one parent run per sequence, and nested under it one run per
step and seed. A step's run has the params task, budget, seeds and source chosen, the
metrics ``return`` (the learning curve at its env steps), ``scratch_return`` (the scratch
baseline's), Eq. 6.1 (``total_reward_ratio``), ``jumpstart`` and the similarity row
(``similarity.<source>``); the parent has the figures and ``summary.json`` as artifacts.
Exporting the same sequence again changes nothing: the parent is found by its
``simknot.source`` tag (an export cut short is marked incomplete and redone).

**TensorBoard** (:func:`to_tensorboard`): event files under
``LOGDIR/<sequence>/<position>-<task>/<method>/seed-<seed>`` and ``.../<method>/mean`` (the seed
mean), scalar ``return`` at each env step, plus ``eq_6_1/total_reward_ratio`` per step at the
step's position. A re-export replaces the sequence's folder.
"""

from __future__ import annotations

import json
import re
import shutil
import time
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from simknot.frames import CurveRun
from simknot.records import SequenceRecord

SOURCE_TAG = "simknot.source"
COMPLETE_TAG = "simknot.export_complete"
MLFLOW_BATCH = 1000
"""Metrics per ``log_batch`` (MLflow's limit)."""


def _key(text: str) -> str:
    """A name MLflow and TensorBoard accept (letters, digits, ``_-. /``)."""
    return re.sub(r"[^A-Za-z0-9_\-. /]", "_", text)


def _step_runs(record: SequenceRecord) -> dict[tuple[int, str], list[CurveRun]]:
    """(position, method) → its runs, in seed order."""
    grouped: dict[tuple[int, str], list[CurveRun]] = defaultdict(list)
    for run in record.runs:
        grouped[(run.position, run.method)].append(run)
    return grouped


def _curve(record: SequenceRecord, run: CurveRun | None) -> list[tuple[int, float]]:
    if run is None:
        return []
    return [(int(p["step"]), float(p["value"])) for p in record.points.get(run.run_id, [])]


def _log_metrics(client: Any, run_id: str, series: dict[str, list[tuple[int, float]]]) -> None:
    from mlflow.entities import Metric

    now = int(time.time() * 1000)
    metrics = [Metric(key, value, now, step) for key, points in series.items()
               for step, value in points]  # fmt: skip
    for start in range(0, len(metrics), MLFLOW_BATCH):
        client.log_batch(run_id, metrics=metrics[start : start + MLFLOW_BATCH])


def _existing_parent(client: Any, experiment_id: str, source: str) -> Any | None:
    """The parent run an earlier export made, or ``None`` (an incomplete one is deleted)."""
    found = client.search_runs(
        [experiment_id], filter_string=f"tags.`{SOURCE_TAG}` = '{source}'", max_results=10
    )
    for run in found:
        if run.data.tags.get(COMPLETE_TAG) == "true":
            return run
        children = client.search_runs(
            [experiment_id], filter_string=f"tags.`mlflow.parentRunId` = '{run.info.run_id}'"
        )
        for child in [*children, run]:
            client.delete_run(child.info.run_id)
    return None


def step_params(record: SequenceRecord, step: dict[str, Any], seed: int) -> dict[str, str]:
    """The MLflow params of one step's run for ``seed``."""
    source = step.get("source_entry_id")
    names = {s.get("entry_id"): s["task_name"] for s in record.steps if s.get("entry_id")}
    return {
        "task": step["task_name"], "position": str(step["position"]), "seed": str(seed),
        "method": record.method, "budget": json.dumps(record.budget), "seeds": str(record.seeds),
        "source_entry_id": str(source), "source_task": str(names.get(source)),
    }  # fmt: skip


def step_series(
    record: SequenceRecord, step: dict[str, Any], seed_index: int
) -> dict[str, list[tuple[int, float]]]:
    """The metrics of one step's run for its ``seed_index``-th seed: key → (step, value)."""
    grouped = _step_runs(record)
    position = step["position"]
    transfer = grouped.get((position, record.method), [])
    scratch = grouped.get((position, "sac"), [])
    series = {
        "return": _curve(record, transfer[seed_index] if seed_index < len(transfer) else None),
        "scratch_return": _curve(
            record, scratch[seed_index] if seed_index < len(scratch) else None
        ),
    }
    metrics = step.get("metrics") or {}
    for name in ("total_reward_ratio", "jumpstart", "asymptotic_return"):
        if isinstance(metrics.get(name), int | float):
            series[name] = [(0, float(metrics[name]))]
    labels = {c.get("entry_id"): c["label"] for c in record.matrix.get("columns", [])}
    for entry, score in (step.get("similarity") or {}).items():
        label = labels.get(entry) or labels.get(_int_or(entry)) or str(entry)
        series[_key(f"similarity.{label.replace(': ', '-')}")] = [(0, float(score))]
    return series


def _int_or(value: Any) -> Any:
    try:
        return int(value)
    except (TypeError, ValueError):
        return value


def to_mlflow(
    record: SequenceRecord,
    tracking_uri: str,
    experiment: str | None = None,
    artifact_location: str | None = None,
) -> str:
    """Export ``record`` to MLflow at ``tracking_uri``; the parent run's id (see the module).

    ``artifact_location`` is where a new experiment keeps its artifacts (MLflow's default
    with a database URI is ``./mlruns`` under the current directory).
    """
    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=tracking_uri)
    name = experiment or f"simknot/{record.name}"
    found = client.get_experiment_by_name(name)
    experiment_id = (
        found.experiment_id
        if found
        else client.create_experiment(name, artifact_location=artifact_location)
    )
    existing = _existing_parent(client, experiment_id, record.source)
    if existing is not None:
        return str(existing.info.run_id)
    parent = client.create_run(experiment_id, run_name=record.name,
                               tags={SOURCE_TAG: record.source, COMPLETE_TAG: "false"})  # fmt: skip
    parent_id = parent.info.run_id
    client.log_batch(parent_id, params=_params({
        "name": record.name, "method": record.method, "budget": json.dumps(record.budget),
        "seeds": str(record.seeds), "steps": str(len(record.steps)),
    }))  # fmt: skip
    score = record.summary.get("total_reward_ratio_sum")
    if isinstance(score, int | float):
        _log_metrics(client, parent_id, {"total_reward_ratio_sum": [(0, float(score))]})
    for step in record.steps:
        for index, seed in enumerate(record.seeds):
            child = client.create_run(
                experiment_id, run_name=f"{step['position']}: {step['task_name']} seed {seed}",
                tags={"mlflow.parentRunId": parent_id, SOURCE_TAG + ".step": str(step["position"])},
            )  # fmt: skip
            client.log_batch(child.info.run_id, params=_params(step_params(record, step, seed)))
            _log_metrics(client, child.info.run_id, step_series(record, step, index))
            client.set_terminated(child.info.run_id)
    _log_files(client, parent_id, record)
    client.set_tag(parent_id, COMPLETE_TAG, "true")
    client.set_terminated(parent_id)
    return str(parent_id)


def _params(values: dict[str, str]) -> list[Any]:
    from mlflow.entities import Param

    return [Param(key, value[:6000]) for key, value in values.items()]


def _log_files(client: Any, run_id: str, record: SequenceRecord) -> None:
    import tempfile

    with tempfile.TemporaryDirectory(prefix="simknot-export-") as tmp:
        folder = Path(tmp)
        (folder / "summary.json").write_text(json.dumps(record.summary, indent=2, default=str))
        for name, content in record.figures.items():
            (folder / "figures").mkdir(exist_ok=True)
            (folder / "figures" / name).write_bytes(content)
        client.log_artifacts(run_id, str(folder))


def _write_scalars(folder: Path, tag: str, points: Iterable[tuple[int, float]]) -> None:
    from tensorboard.compat.proto.event_pb2 import Event
    from tensorboard.compat.proto.summary_pb2 import Summary
    from tensorboard.summary.writer.event_file_writer import EventFileWriter

    folder.mkdir(parents=True, exist_ok=True)
    writer = EventFileWriter(str(folder))
    now = time.time()
    for step, value in points:
        summary = Summary(value=[Summary.Value(tag=tag, simple_value=value)])
        writer.add_event(Event(wall_time=now, step=step, summary=summary))
    writer.close()


def to_tensorboard(record: SequenceRecord, logdir: str | Path) -> Path:
    """Write ``record``'s curves as TensorBoard event files; the sequence's folder."""
    root = Path(logdir) / _key(record.name)
    if root.exists():
        shutil.rmtree(root)  # a re-export replaces what an earlier one wrote
    names = {s["position"]: s["task_name"] for s in record.steps}
    for (position, method), runs in sorted(_step_runs(record).items()):
        folder = root / _key(f"{position}-{names.get(position, position)}") / _key(method)
        curves = [_curve(record, run) for run in runs]
        for run, curve in zip(runs, curves, strict=True):
            _write_scalars(folder / f"seed-{run.seed}", "return", curve)
        by_step: dict[int, list[float]] = defaultdict(list)
        for curve in curves:
            for step, value in curve:
                by_step[step].append(value)
        mean = [(step, sum(v) / len(v)) for step, v in sorted(by_step.items())]
        _write_scalars(folder / "mean", "return", mean)
    ratios = [(s["position"], float(s["total_reward_ratio"])) for s in record.steps
              if isinstance(s.get("total_reward_ratio"), int | float)]  # fmt: skip
    _write_scalars(root / "eq_6_1", "total_reward_ratio", ratios)
    return root
