"""``transfer``: SimKnoT (or a baseline, or APGT) for one target against a knowledge base.

Nothing is consolidated (sequences do that). A ``transfer-matrix`` runs one per (target,
source) pair with the source forced (``source_entry_id``). Discrete targets run Chapter 4's
transfer (``workers.jobs.values``).
"""

from __future__ import annotations

from typing import Any

from contract.specs import TransferSpec
from workers.core.envs import is_discrete_task
from workers.core.metrics import total_reward
from workers.core.transfer import TransferHooks, TransferRequest, TransferResult
from workers.core.transfer import run_transfer as run_core_transfer
from workers.core.transfer.cells import mean_over_seeds, most_chosen, row_details
from workers.core.transfer.matrix import forced_budget, outcome_of
from workers.core.transfer.record import transfer_slot_record
from workers.jobs.apgt import apgt_transfer
from workers.jobs.entries import local_entries, service_ids
from workers.jobs.fanout import FannedOutScoring
from workers.jobs.recording import CurveRecorder
from workers.jobs.runner import JobRun
from workers.jobs.specs import budget_for_task, task_spec
from workers.jobs.values import value_transfer


def transfer_job(run: JobRun) -> dict[str, Any]:
    """A standalone transfer job: its similarity row, choice, curves and phases."""
    spec = run.spec_as(TransferSpec)
    if is_discrete_task(task_spec(spec.task)):
        return _discrete_transfer(run, spec)
    if spec.method == "apgt":
        return apgt_transfer(run, spec, _sources(run, spec))
    result, run_ids = _continuous_transfer(run, spec)
    try:
        entries = service_ids(_sources(run, spec))
        scores = mean_over_seeds(result.similarity, lambda pair: pair.similarity.score)
        chosen = most_chosen(result.chosen)
        curve = result.trainer.curve
        means = curve.mean_returns().mean(axis=1).tolist() if curve.steps else []
        return {
            "similarity": {str(entries[k]): v for k, v in scores.items()},
            "similarity_details": row_details(result.similarity, entries),
            "chosen_entry_id": None if chosen is None else entries[chosen],
            "run_ids": run_ids,
            "total_reward": total_reward(curve.steps, means) if curve.steps else 0.0,
            "phases": [vars(p) for p in result.phases],
            "matrix_pair": outcome_of(result).to_dict(),
            "skill_check": None if result.skill_check is None else result.skill_check.to_dict(),
            **transfer_slot_record(result, entries),
        }
    finally:
        result.trainer.close()


def _sources(run: JobRun, spec: TransferSpec) -> dict[int, Any]:
    """The continuous entries to compare with (only the forced one, if any), by service id."""
    if spec.knowledge_base_id is None:
        return {}
    only = None if spec.source_entry_id is None else {spec.source_entry_id}
    entries = local_entries(run, spec.knowledge_base_id, only)
    if spec.source_entry_id is not None and spec.source_entry_id not in entries:
        raise ValueError(
            f"entry {spec.source_entry_id} is not a continuous entry of this knowledge base"
        )
    return entries


def _continuous_transfer(run: JobRun, spec: TransferSpec) -> tuple[TransferResult, list[int]]:
    """Algorithm 1 (or a baseline) against the knowledge base as it is now."""
    budget = budget_for_task(spec.task, spec.budget)
    if spec.source_entry_id is not None:  # a forced source: no judge (a matrix cell)
        budget = forced_budget(budget)
    entries = _sources(run, spec)
    config = {"method": spec.method, "budget": budget.to_dict(), "task": spec.task.model_dump()}
    scorer = None
    fan_out = run.settings.fan_out and spec.source_entry_id is None  # forced: align here
    if entries and fan_out and spec.knowledge_base_id is not None:
        scorer = FannedOutScoring(
            run, spec.task, spec.knowledge_base_id, budget.to_dict(), service_ids(entries),
            "transfer",
        )  # fmt: skip
    with CurveRecorder(run, "transfer", spec.seeds, budget.total_steps, config) as recorder:
        result = run_core_transfer(
            TransferRequest(
                task_spec(spec.task), list(entries.values()), spec.method, budget, spec.seeds
            ),
            TransferHooks(callback=recorder, should_stop=run.should_stop, score_entries=scorer),
        )
    if result.stopped:
        result.trainer.close()
    run.check()
    return result, recorder.run_ids


def _discrete_transfer(run: JobRun, spec: TransferSpec) -> dict[str, Any]:
    """Chapter 4's transfer against the discrete entries."""
    if spec.knowledge_base_id is None:
        raise ValueError("a discrete transfer needs a knowledge base")
    value = value_transfer(run, spec, spec.knowledge_base_id)
    try:
        steps, runs = value.curves()
        return {
            "similarity": value.similarity,
            "value_similarity": value.value_similarity,
            "chosen_entry_id": value.chosen,
            "run_ids": value.run_ids,
            "total_reward": total_reward(steps, runs.mean(axis=0).tolist()),
            "phases": [vars(p) for p in value.result.phases],
        }
    finally:
        value.result.learner.close()
