"""``transfer-matrix`` jobs: every target against every entry, one child job per pair.

The parent creates, per target, one ``transfer`` child per continuous entry (that entry
forced as the source) and one plain-SAC child, all keyed so that a redelivered parent finds
the same children (those that finished are not run again). N workers then take the children
about N× faster; while it waits, the parent runs any child nobody has taken after the
fan-out grace, so a single worker finishes the matrix alone. The result is the matrix of
``workers.core.transfer.matrix`` (with service ids), and its figure is uploaded. Sources are
labelled by their tasks' names (``ip-dense``; ``ip-dense #3`` and ``ip-dense #5`` where two
entries share one), and ``entry_ids`` maps each label to its entry.
"""

from __future__ import annotations

from typing import Any

from contract.specs import TransferMatrixSpec, TransferSpec
from workers.core.transfer.matrix import (
    SCRATCH,
    PairOutcome,
    summarise_matrix,
    summarise_target,
)
from workers.jobs.fanout import finished_children
from workers.jobs.runner import JobRun
from workers.jobs.service_ports import TaskNames
from workers.jobs.transfer import transfer_job
from workers.reports.labels import entry_labels
from workers.reports.transfer_matrix import transfer_matrix_figure


def _children(
    run: JobRun, spec: TransferMatrixSpec, entry_ids: list[int]
) -> dict[int, tuple[int, str]]:
    """Create (or find again) every pair's child: child id → (target index, source key)."""
    children: dict[int, tuple[int, str]] = {}
    for index, task in enumerate(spec.targets):
        for source in [SCRATCH, *(str(e) for e in entry_ids)]:
            forced = source != SCRATCH
            child_spec = TransferSpec(
                task=task, task_id=task.id, knowledge_base_id=spec.knowledge_base_id,
                method="simknot" if forced else "sac", budget=spec.budget, seeds=spec.seeds,
                source_entry_id=int(source) if forced else None,
            )  # fmt: skip
            child = run.client.create_child(
                "transfer", run.id, child_spec.model_dump(mode="json"), task.id,
                f"job-{run.id}:matrix:{index}:{source}",
            )  # fmt: skip
            children[child["id"]] = (index, source)
    return children


def _wait(run: JobRun, children: dict[int, tuple[int, str]]) -> dict[int, dict[str, Any]]:
    """Every child's result, running here those that no other worker took in time."""

    def describe(child_id: int) -> str:
        target, source = children[child_id]
        return f"transfer job {child_id} (target {target}, source {source})"

    results: dict[int, dict[str, Any]] = {}
    for job in finished_children(run, list(children), transfer_job, run.should_stop, describe):
        results[job["id"]] = job["result"]
        run.report(phase="matrix", progress=len(results) / len(children))
    run.check()  # stopped while waiting: cancelled
    return results


def source_labels(
    run: JobRun, spec: TransferMatrixSpec, entries: list[dict[str, Any]]
) -> dict[str, str]:
    """Each source's label by entry id as text: its task's name, `` #id`` where names repeat.

    The matrix's ``cells``, ``chosen`` and ``best`` are keyed by these labels, and its
    ``entry_ids`` maps them back to the entries. No source is labelled ``scratch``: that key
    is the plain-SAC run's.
    """
    labels = entry_labels(entries, TaskNames(run, spec.targets), reserved=[SCRATCH])
    return {str(entry_id): label for entry_id, label in labels.items()}


def transfer_matrix_job(run: JobRun) -> dict[str, Any]:
    """The realised-transfer matrix of the job's targets against its knowledge base."""
    spec = run.spec_as(TransferMatrixSpec)
    entries = [e for e in run.client.entries(spec.knowledge_base_id) if e["kind"] == "continuous"]
    if not entries:
        raise ValueError(f"knowledge base {spec.knowledge_base_id} has no continuous entries")
    names = source_labels(run, spec, entries)
    run.report(phase="matrix", progress=0.0)
    children = _children(run, spec, [e["id"] for e in entries])
    results = _wait(run, children)
    by_target: list[dict[str, PairOutcome]] = [{} for _ in spec.targets]
    for child_id, (index, source) in children.items():
        by_target[index][source] = PairOutcome.from_dict(results[child_id]["matrix_pair"])
    rows = []
    for task, pairs in zip(spec.targets, by_target, strict=True):
        label = task.name or task.env_id
        rows.append(summarise_target(label, {names.get(k, k): v for k, v in pairs.items()}))
    matrix = summarise_matrix(rows)
    matrix["entry_ids"] = {names[k]: int(k) for k in names}
    matrix["child_job_ids"] = sorted(children)
    figure = transfer_matrix_figure(
        matrix, run.scratch("matrix") / "transfer-matrix.png", f"job {run.id}"
    )
    matrix["figure_artifact_id"] = run.client.upload(
        figure, "figure", f"job-{run.id}:transfer-matrix.png", run.id, "image/png",
        {"name": "transfer-matrix"},
    )  # fmt: skip
    return matrix
