"""Job bodies: what users read and submit."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal, Self

from pydantic import Field, field_validator, model_validator

from contract.budgets import with_transfer_mode
from contract.common import Input, Output, ResourceId, Seeds, Steps
from service.schemas.budgets import Budget, TransferModeName
from service.schemas.sequences import Method


class JobOut(Output):
    """A job's durable state. ``progress`` is in [0, 1]; ``phase`` names what it is doing.

    ``heartbeat_age_seconds`` and ``stale`` are computed by the service when it answers (so a
    client's clock does not matter): the seconds since the running job's last heartbeat (or
    its start, before the first one), and whether that exceeds ``HEARTBEAT_TIMEOUT_SECONDS``,
    i.e. the reaper will take the job from its silent worker. Both are ``None``/``false``
    unless the job is ``running``.
    """

    id: int
    kind: str
    status: str
    progress: float
    phase: str | None
    error: str | None
    queue: str
    parent_id: int | None
    sequence_id: int | None
    task_id: int | None
    attempts: int
    worker: str | None
    cancel_requested: bool
    spec: dict[str, Any]
    result: dict[str, Any] | None
    created_at: datetime
    dispatched_at: datetime | None
    started_at: datetime | None
    heartbeat_at: datetime | None
    finished_at: datetime | None
    heartbeat_age_seconds: float | None = None
    stale: bool = False


class JobEventOut(Output):
    """One transition in a job's history, oldest first.

    ``event`` is one of ``queued`` (detail: ``kind``, ``queue``, ``parent_id``),
    ``dispatched`` (``resend`` when the reaper sent it again), ``started`` (``worker``,
    ``attempt``), ``phase`` (``phase``, ``progress``; only when a heartbeat changes the phase),
    ``cancel_requested`` (``status``: the one it had), ``cancelled`` (``from_status``,
    ``with_job``: the job whose cancel took it), ``succeeded`` (``worker``), ``failed``
    (``error``, truncated, ``phase``, ``worker``; from the reaper ``reason`` and ``attempt``
    instead of ``phase``) and ``requeued`` (``reason``, ``attempt``, ``worker``).
    """

    id: int
    job_id: int
    at: datetime
    event: str
    detail: dict[str, Any]


class ProbeJob(Input):
    """Read a task's observation and action spaces again."""

    kind: Literal["probe"]
    task_id: ResourceId


class TrainJob(Input):
    """SAC from scratch.

    With ``knowledge_base_id``, the result is consolidated there as an entry (pre-filling a
    knowledge base, Table 6.1).
    """

    kind: Literal["train"]
    task_id: ResourceId
    knowledge_base_id: ResourceId | None = None
    budget: Budget = "cpu"
    steps: Steps | None = None
    seeds: Seeds


class AlignJob(Input):
    """ReBA alignment and Eq. 5.12 similarity of one target task against one entry."""

    kind: Literal["align"]
    task_id: ResourceId
    entry_id: ResourceId
    budget: Budget = "cpu"
    seeds: Seeds


class TransferJob(Input):
    """SimKnoT (or a baseline) for one target task against a knowledge base."""

    kind: Literal["transfer"]
    task_id: ResourceId
    knowledge_base_id: ResourceId
    method: Method = "simknot"
    """``simknot``, ``simknot-lss``, ``sac``, ``sac-fbo``, or ``apgt`` (PPO biased by the
    nearest source critic through hand-coded state mappings; docs/apgt.md)."""
    budget: Budget = "cpu"
    transfer_mode: TransferModeName | None = Field(default=None, exclude=True)
    """How the chosen source enters the target's learner; folded into ``budget``."""

    @model_validator(mode="after")
    def _fold_transfer_mode(self) -> Self:
        self.budget = with_transfer_mode(self.budget, self.transfer_mode)
        return self

    seeds: Seeds
    source_entry_id: ResourceId | None = None
    """Force this entry of the knowledge base as the source (``simknot``; with ``apgt``,
    the only candidate source)."""


class TransferMatrixJob(Input):
    """Does the similarity predict transfer? Each target against every entry, forced.

    One child ``transfer`` job per (target, entry) with the entry forced as the source, and
    one plain-SAC child per target, on the same seeds; the result has, per target, Eq. 5.12
    beside the realised Eq. 6.1 of every source, Spearman's ρ and the regret of SimKnoT's
    choice (``docs/service.md``).
    """

    kind: Literal["transfer-matrix"]
    task_ids: Annotated[list[ResourceId], Field(min_length=1, max_length=12)]
    knowledge_base_id: ResourceId
    budget: Budget = "cpu"
    transfer_mode: TransferModeName | None = Field(default=None, exclude=True)
    """How the chosen source enters the target's learner; folded into ``budget``."""

    @model_validator(mode="after")
    def _fold_transfer_mode(self) -> Self:
        self.budget = with_transfer_mode(self.budget, self.transfer_mode)
        return self

    seeds: Seeds

    @field_validator("task_ids")
    @classmethod
    def _distinct(cls, value: list[int]) -> list[int]:
        if len(set(value)) != len(value):
            raise ValueError("task_ids must not repeat a task")
        return value


UserJob = ProbeJob | TrainJob | AlignJob | TransferJob | TransferMatrixJob
JobCreate = Annotated[UserJob, Field(discriminator="kind")]
"""A job a user submits directly (sequences are submitted through ``POST /sequences``)."""
