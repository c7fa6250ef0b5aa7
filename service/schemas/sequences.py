"""Sequence bodies."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from contract.budgets import with_transfer_mode
from contract.common import Input, Name, Output, ResourceId, Seeds
from contract.similarity import CellDetails
from contract.specs import check_guard
from service.schemas.budgets import Budget, TransferModeName
from service.schemas.tasks import TaskCreate

Method = Literal["simknot", "simknot-lss", "sac", "sac-fbo", "apgt"]
"""Algorithm 1 and its SAC baselines, or APGT (PPO biased by the nearest source critic)."""
DiscreteSimilarity = Literal["state", "action"]


class SequenceCreate(Input):
    """A lifelong task sequence: tasks learned in this order against a knowledge base.

    ``tasks`` holds task ids or inline task bodies (registered on the way in).
    ``knowledge_base_id`` ``null`` makes a new, empty knowledge base named after the sequence.
    """

    name: Name
    knowledge_base_id: ResourceId | None = None
    tasks: list[ResourceId | TaskCreate] = Field(min_length=1, max_length=1000)
    method: Method = "simknot"
    budget: Budget = "cpu"
    transfer_mode: TransferModeName | None = Field(default=None, exclude=True)
    """How the chosen source enters the target's learner (``seed``, ``warm-start``,
    ``roll-in``); folded into the budget (``budget.transfer_mode``), which may name it too.
    ``null``: the budget's, else the default (``warm-start``)."""
    seeds: Seeds
    baseline: bool = True
    """Also train each task from scratch with ``sac`` on the same seeds (Eq. 6.1 needs it)."""
    guard: bool = False
    """Learn from scratch when no entry is similar enough (guard against negative transfer)."""
    discrete_similarity: DiscreteSimilarity = "state"
    """Which of Chapter 4's scores picks the source of a discrete target: the mean of the
    state similarities I^S (``state``) or of the action similarities I^A (``action``)."""
    concurrent_baseline: bool | None = None
    """Train each continuous step's scratch baseline in a second process beside its transfer
    run, on the same worker (``null``: when the worker has a spare core and the task has at
    least 5,000 steps). The curves are the same either way."""
    reuse_baselines: bool = True
    """Reuse a scratch baseline already trained (by any sequence) with the same task spec,
    seeds, budget and code version, instead of training it again; the step's
    ``metrics.baseline`` says where its baseline came from."""

    @model_validator(mode="after")
    def _fold_transfer_mode(self) -> SequenceCreate:
        self.budget = with_transfer_mode(self.budget, self.transfer_mode)
        return self

    @field_validator("guard")
    @classmethod
    def _guard_needs_a_similarity(cls, guard: bool, info: ValidationInfo) -> bool:
        """No guard with ``apgt``: it computes no Eq. 5.12 score to guard with."""
        return check_guard(str(info.data.get("method", "simknot")), guard)


class SequenceCreated(Output):
    """What ``POST /sequences`` answers (202, ``Location`` header to the sequence)."""

    id: int
    status: str
    knowledge_base_id: int
    job_id: int
    similarity_matrix_id: int


class StepOut(Output):
    """One task of a sequence. ``similarity`` maps entry ids (as strings) to scores.

    ``similarity`` and ``similarity_details`` are the step's row of the sequence's similarity
    matrix (the cells are their only copy: a deleted entry leaves both at once).
    """

    position: int
    task_id: int
    task_name: str
    """The task's name (as registered), so a reader needs no request per task."""
    status: str
    phase: str | None
    job_id: int | None
    source_entry_id: int | None
    entry_id: int | None
    similarity: dict[str, float]
    similarity_details: dict[str, CellDetails]
    """Beside each score of ``similarity``: references, margin, diagnostics (empty where
    none were recorded)."""
    total_reward_ratio: float | None
    metrics: dict[str, Any]
    error: str | None
    started_at: datetime | None
    finished_at: datetime | None


class SequenceOut(Output):
    """A sequence, its steps and the id of its similarity matrix."""

    id: int
    name: str
    knowledge_base_id: int
    method: str
    budget: Any
    seeds: list[int]
    options: dict[str, Any]
    status: str
    error: str | None
    job_id: int | None
    similarity_matrix_id: int | None
    steps: list[StepOut]
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None


class SequenceSummary(Output):
    """A sequence in a list: no steps, but what a dashboard row shows of them.

    The step fields are computed for a whole page at once (a fixed number of grouped
    queries, however many sequences the page holds).
    """

    id: int
    name: str
    knowledge_base_id: int
    method: str
    status: str
    created_at: datetime
    finished_at: datetime | None
    n_tasks: int
    """How many steps (tasks) the sequence has."""
    task_names: list[str]
    """The steps' task names, in step order."""
    steps_done: int
    """How many steps succeeded."""
    progress: float = Field(ge=0.0, le=1.0)
    """1.0 once the sequence succeeded; else the sequence job's progress where it reported
    one (above 0), else ``steps_done / n_tasks``."""
    total_reward_ratio_sum: float | None
    """The sum of the steps' Eq. 6.1 ratios that are known (``null`` when none is, or when
    the sum is beyond a float)."""
    current_step: int | None
    """The position of the running step (the first, should there be several), else ``null``."""
