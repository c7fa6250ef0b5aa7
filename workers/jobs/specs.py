"""From a job's typed spec (``contract.specs``) to the core's task spec and budget."""

from __future__ import annotations

from typing import Any

from contract.specs import TaskRecord
from workers.core.envs import TaskSpec
from workers.core.envs.factory import task_family
from workers.core.transfer import TransferBudget, budget_for


def task_spec(task: TaskRecord) -> TaskSpec:
    """The core's spec of a service task."""
    return TaskSpec.from_dict(task.model_dump())


def budget_for_task(task: TaskRecord, budget: Any) -> TransferBudget:
    """The budget for this task's env family (phases differ for HalfCheetah and the rest)."""
    return budget_for(budget, task_family(task_spec(task)))
