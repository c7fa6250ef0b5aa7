"""Every job kind, the Celery task name a worker registers for it, and its default queue.

The service enqueues by name only (it never imports ``workers``); the worker side registers
tasks under exactly these names.
"""

from __future__ import annotations

from typing import Final, Literal, get_args

JobKind = Literal["probe", "train", "align", "transfer", "sequence", "transfer-matrix"]
JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]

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
