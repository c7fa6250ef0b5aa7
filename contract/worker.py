"""Bodies of the worker-facing endpoints (``/api/v1/worker/...``, worker tokens only).

The service validates them; the worker's client builds them (``workers/client.py``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from contract.common import (
    MAX_BYTES,
    MAX_STEPS,
    FiniteFloat,
    Input,
    JsonObject,
    Output,
    ResourceId,
    Seed,
)
from contract.jobs import JobKind, JobStatus
from contract.similarity import CellDetails

ArtifactKind = Literal["policy", "dataset", "entry", "checkpoint", "figure", "report", "other"]
WorkerName = Annotated[str, Field(min_length=1, max_length=200, examples=["celery@host-1"])]
Phase = Annotated[str, Field(min_length=1, max_length=50)]


class JobStart(Input):
    """Claim a job: ``queued`` → ``running`` (or resume one whose worker went silent)."""

    worker: WorkerName


class Heartbeat(Input):
    """I am alive; optionally, how far along I am."""

    worker: WorkerName
    progress: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    phase: Phase | None = None


class HeartbeatAck(Output):
    """The job's status; ``cancel_requested`` true means stop now (cooperative cancel)."""

    status: str
    cancel_requested: bool


class JobSucceed(Input):
    """The job is done; ``result`` holds its summary numbers.

    A ``probe`` job's result is ``{"observation_space", "action_space", "max_episode_steps"}``
    and fills in the task's ``spaces`` and ``kind``.
    """

    result: JsonObject = Field(default_factory=dict)
    worker: WorkerName | None = None
    """Who reports it; if given, it must be the worker holding the job (else 409)."""


class JobFail(Input):
    """The job failed: the exception's message, and the phase it failed in."""

    error: str = Field(min_length=1, max_length=20_000)
    worker: WorkerName | None = None
    """Who reports it; if given, it must be the worker holding the job (else 409)."""
    phase: Phase | None = None


class ChildJobCreate(Input):
    """A job a worker fans out (e.g. one ``align`` per knowledge-base entry)."""

    kind: JobKind
    parent_id: ResourceId
    spec: JsonObject = Field(default_factory=dict)
    task_id: ResourceId | None = None
    queue: Annotated[str, Field(min_length=1, max_length=50)] | None = None


class RunCreate(Input):
    """One seed of one training of a job; ``(job_id, name, seed)`` is its natural key."""

    job_id: ResourceId
    name: Annotated[str, Field(min_length=1, max_length=100, examples=["transfer", "baseline"])]
    seed: Seed
    config: JsonObject = Field(default_factory=dict)
    info: JsonObject = Field(default_factory=dict)


class MetricSeriesBatch(Input):
    """Points of one key, column-wise; a step posted again replaces its value."""

    key: Annotated[str, Field(min_length=1, max_length=100, examples=["episode_return"])]
    steps: list[Annotated[int, Field(ge=0, lt=2**62, strict=True)]]
    values: list[FiniteFloat]

    @model_validator(mode="after")
    def _same_length(self) -> MetricSeriesBatch:
        if len(self.steps) != len(self.values):
            raise ValueError(
                f"steps ({len(self.steps)}) and values ({len(self.values)}) differ in length"
            )
        if len(set(self.steps)) != len(self.steps):
            raise ValueError("steps must be distinct within a batch")
        return self


class MetricBatch(Input):
    """A batch of metric points (up to ``max_metric_points`` in all; NaN/inf rejected)."""

    series: list[MetricSeriesBatch] = Field(min_length=1, max_length=100)


class MetricBatchAck(Output):
    """How many points the batch carried."""

    run_id: int
    points: int


class ArtifactCreate(Input):
    """Register a file.

    With ``uri`` for bytes a worker wrote to the store itself; without it, to upload them next
    through ``PUT /worker/artifacts/{id}/content``.
    """

    kind: ArtifactKind
    filename: Annotated[str, Field(min_length=1, max_length=300, pattern=r"^[^/\\]+$")]
    media_type: str = Field(default="application/octet-stream", max_length=100)
    uri: Annotated[str, Field(min_length=1, max_length=1000)] | None = None
    size_bytes: Annotated[int, Field(ge=0, le=MAX_BYTES, strict=True)] | None = None
    sha256: Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")] | None = None
    metadata: JsonObject = Field(default_factory=dict)
    job_id: ResourceId | None = None


class EntryCreate(Input):
    """Consolidate a learned task into a knowledge base."""

    task_id: ResourceId
    kind: Literal["continuous", "discrete"] = "continuous"
    n_transitions: Annotated[int, Field(ge=0, le=MAX_STEPS, strict=True)]
    final_return: FiniteFloat | None = None
    policy_artifact_id: ResourceId | None = None
    dataset_artifact_id: ResourceId | None = None
    job_id: ResourceId | None = None
    metadata: JsonObject = Field(default_factory=dict)


class StepUpdate(Input):
    """What a worker knows about one step of a sequence; omitted fields stay as they are.

    ``similarity`` is stored as the step's row of the sequence's similarity matrix (and only
    there), with ``similarity_details`` (sent in the same update) beside its scores.
    """

    status: JobStatus | None = None
    phase: Phase | None = None
    job_id: ResourceId | None = None
    source_entry_id: ResourceId | None = None
    entry_id: ResourceId | None = None
    similarity: dict[str, FiniteFloat] | None = None
    similarity_details: dict[str, CellDetails] | None = None
    total_reward_ratio: FiniteFloat | None = None
    metrics: JsonObject | None = None
    error: str | None = Field(default=None, max_length=20_000)

    def provided(self) -> dict[str, Any]:
        """The fields the worker sent."""
        return {name: getattr(self, name) for name in self.model_fields_set}
