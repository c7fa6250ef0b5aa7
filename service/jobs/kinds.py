"""Every job kind, the Celery task name a worker registers for it, and its default queue.

Defined once in ``contract.jobs`` (the service enqueues by name only and never imports
``workers``; the worker registers tasks under exactly these names).
"""

from contract.jobs import (
    JOB_KINDS,
    JOB_STATUSES,
    QUEUES,
    TASK_NAMES,
    TERMINAL_STATUSES,
    JobKind,
    JobStatus,
)

__all__ = [
    "JOB_KINDS",
    "JOB_STATUSES",
    "QUEUES",
    "TASK_NAMES",
    "TERMINAL_STATUSES",
    "JobKind",
    "JobStatus",
]
