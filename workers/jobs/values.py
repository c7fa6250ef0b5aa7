"""Discrete ``transfer`` jobs: Chapter 4's similarity and Q transfer, and their curves.

The target is compared with the knowledge base's discrete entries only (a knowledge base may
hold both kinds). Curves are posted per seed with the training episode as their step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contract.specs import TransferSpec
from workers.core.tabular.budget import tabular_budget_for
from workers.core.tabular.qlearning import curve_of
from workers.core.tabular.value_transfer import (
    ValueSource,
    ValueTransferResult,
    run_value_transfer,
)
from workers.core.transfer.cells import mean_over_seeds, most_chosen
from workers.jobs.entries import local_entries, service_ids
from workers.jobs.recording import CurveRecorder
from workers.jobs.runner import JobRun
from workers.jobs.specs import task_spec


@dataclass
class ValueStep:
    """A discrete transfer's outcome, in service terms."""

    result: ValueTransferResult
    similarity: dict[str, float]
    """Service entry id → the chosen score (mean I^S or I^A), averaged over the seeds."""
    value_similarity: dict[str, dict[str, float]]
    """Service entry id → both scores."""
    chosen: int | None
    run_ids: list[int]

    def curves(self) -> tuple[list[int], np.ndarray]:
        """Evaluation episodes and the mean greedy return per seed, ``(seeds, points)``."""
        episodes, returns = curve_of(self.result.learner)
        return episodes.tolist(), returns


def value_transfer(run: JobRun, spec: TransferSpec, knowledge_base_id: int) -> ValueStep:
    """Chapter 4's transfer against the knowledge base's discrete entries as they are now."""
    entries = local_entries(run, knowledge_base_id, kind="discrete")
    to_service = service_ids(entries)
    sources = [ValueSource(entry.id, entry.q_table()) for entry in entries.values()]
    budget, score, task = tabular_budget_for(spec.budget), spec.discrete_similarity, spec.task
    config = {"method": f"value-{score}", "budget": budget.to_dict(), "task": task.model_dump()}
    with CurveRecorder(run, "transfer", spec.seeds, budget.episodes, config) as recorder:
        result = run_value_transfer(
            task_spec(task), sources, budget, spec.seeds, score, on_eval=recorder.on_eval,
            on_phase=recorder.on_phase, should_stop=run.should_stop,
        )  # fmt: skip
    run.check()

    state = mean_over_seeds(result.similarity, lambda s: s.state_score)
    action = mean_over_seeds(result.similarity, lambda s: s.action_score)
    most = most_chosen(result.chosen)
    return ValueStep(
        result=result,
        similarity={str(to_service[k]): (state if score == "state" else action)[k] for k in state},
        value_similarity={
            str(to_service[k]): {"state": state[k], "action": action[k]} for k in state
        },
        chosen=None if most is None else to_service[most],
        run_ids=recorder.run_ids,
    )
