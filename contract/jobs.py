"""Job kinds, statuses, Celery task names and default queues."""

from __future__ import annotations

from typing import Final, Literal, get_args

JobKind = Literal["probe", "train", "align", "transfer", "sequence", "transfer-matrix"]
JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]
"""A job's (and a sequence's, and a step's) status."""

JOB_KINDS: Final[tuple[str, ...]] = get_args(JobKind)
JOB_STATUSES: Final[tuple[str, ...]] = get_args(JobStatus)
TERMINAL_STATUSES: Final[frozenset[str]] = frozenset({"succeeded", "failed", "cancelled"})

TASK_NAMES: Final[dict[str, str]] = {kind: f"simknot.{kind}" for kind in JOB_KINDS}
"""Celery task name per job kind; the message carries only ``job_id``."""

QUEUES: Final[dict[str, str]] = {
    "probe": "probe",
    "train": "train",
    "align": "align",
    "transfer": "train",
    "sequence": "sequence",
    "transfer-matrix": "sequence",
}
"""Default queue per kind, so long jobs can get workers of their own."""

QUEUE_NAMES: Final[tuple[str, ...]] = tuple(dict.fromkeys(QUEUES.values()))
"""Every queue a worker may consume, in first-use order."""
