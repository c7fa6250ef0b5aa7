"""Sending jobs to the Celery broker by task name (the service never imports ``workers``).

A job is committed to the database first and sent second; if the broker is down the job stays
``queued`` with ``dispatched_at`` unset and the reaper loop sends it again, so a submitted job
is never lost.
"""

from __future__ import annotations

import logging
from typing import Protocol

from celery import Celery

from service.jobs.kinds import TASK_NAMES

log = logging.getLogger(__name__)


def celery_task_id(job_id: int) -> str:
    """The Celery task id of a job's message (stable, so a cancel can revoke it)."""
    return f"simknot-job-{job_id}"


class Dispatcher(Protocol):
    """Where jobs go once committed."""

    def send(self, job_id: int, kind: str, queue: str) -> bool:
        """Send one job's message; ``False`` if the broker could not take it."""

    def revoke(self, job_id: int) -> None:
        """Best effort: tell workers to drop or stop a job's message."""

    def ping(self) -> None:
        """Raise if the broker cannot be reached."""

    def close(self) -> None:
        """Release connections."""


class CeleryDispatcher:
    """Sends ``simknot.<kind>`` tasks with ``{"job_id": id}`` to the kind's queue."""

    def __init__(self, broker_url: str, connect_timeout: float = 3.0) -> None:
        self.broker_url = broker_url
        self.app = Celery("simknot-service", broker=broker_url, set_as_current=False)
        self.app.conf.update(
            broker_connection_timeout=connect_timeout,
            broker_connection_retry_on_startup=False,
            task_create_missing_queues=True,
            task_serializer="json",
            accept_content=["json"],
        )
        self._connect_timeout = connect_timeout

    def send(self, job_id: int, kind: str, queue: str) -> bool:
        """Send the job; a broker error is logged and reported as ``False``."""
        try:
            self.app.send_task(
                TASK_NAMES[kind],
                kwargs={"job_id": job_id},
                queue=queue,
                task_id=celery_task_id(job_id),
                retry=True,
                retry_policy={"max_retries": 1, "interval_start": 0, "interval_step": 0.2},
            )
        except Exception as exc:  # any broker/transport failure: the reaper resends
            log.warning("could not send job %s to the broker: %s", job_id, exc)
            return False
        return True

    def revoke(self, job_id: int) -> None:
        """Broadcast a revoke.

        Transports without broadcast (SQLite) rely on the cooperative cancel heartbeats carry.
        """
        try:
            self.app.control.revoke(celery_task_id(job_id))
        except Exception as exc:  # best effort by design
            log.info("revoke of job %s not broadcast: %s", job_id, exc)

    def ping(self) -> None:
        """Open (and close) a broker connection."""
        with self.app.connection_for_write() as connection:
            connection.ensure_connection(max_retries=1, timeout=self._connect_timeout)

    def close(self) -> None:
        """Close the producer pool."""
        self.app.close()
