"""Running one job: claim, heartbeats (which carry cancellation), result or failure."""

from __future__ import annotations

import logging
import os
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from workers.client import JobTakenError, ServiceClient
from workers.settings import WorkerSettings

log = logging.getLogger(__name__)


class JobCancelledError(Exception):
    """The service said to stop (the job was cancelled, or taken from this worker)."""


@dataclass
class JobRun:
    """A claimed job while it runs: its spec, progress, and the stop signal."""

    job: dict[str, Any]
    attempt: int
    client: ServiceClient
    settings: WorkerSettings
    worker: str
    phase: str | None = None
    progress: float = 0.0
    stop: threading.Event = field(default_factory=threading.Event)

    @property
    def id(self) -> int:
        """The job's id."""
        job_id: int = self.job["id"]
        return job_id

    @property
    def spec(self) -> dict[str, Any]:
        """What to do."""
        spec: dict[str, Any] = self.job["spec"]
        return spec

    def report(self, phase: str | None = None, progress: float | None = None) -> None:
        """Remember the phase and progress (the next heartbeat sends them)."""
        if phase is not None:
            self.phase = phase
        if progress is not None:
            self.progress = min(max(progress, 0.0), 1.0)

    def should_stop(self) -> bool:
        """The cooperative check the core's loops call."""
        return self.stop.is_set()

    def check(self) -> None:
        """Raise ``JobCancelledError`` if the service said to stop."""
        if self.stop.is_set():
            raise JobCancelledError(f"job {self.id} was cancelled or taken")

    def beat(self) -> None:
        """One heartbeat; sets ``stop`` when the service says so."""
        try:
            answer = self.client.heartbeat(self.id, self.worker, self.progress, self.phase)
        except JobTakenError as exc:
            log.warning("job %s: %s; stopping", self.id, exc.detail)
            self.stop.set()
            return
        if answer.get("cancel_requested"):
            log.info("job %s was cancelled; stopping", self.id)
            self.stop.set()


def worker_name() -> str:
    """This process's name in the service (host and pid: unique per delivery holder)."""
    return f"{socket.gethostname()}:{os.getpid()}"


Handler = Callable[[JobRun], dict[str, Any]]


def run_job(job_id: int, handler: Handler, settings: WorkerSettings) -> str:
    """Claim ``job_id``, run ``handler`` with heartbeats, and report how it ended.

    Returns:
        ``succeeded``, ``failed``, ``cancelled`` or ``dropped`` (the service refused the
        claim: the job ended or another live worker holds it).
    """
    client = ServiceClient(settings.api_url, settings.token())
    name = worker_name()
    try:
        try:
            claimed = client.start(job_id, name)
        except JobTakenError as exc:
            log.info("dropping job %s: %s", job_id, exc.detail)
            return "dropped"
        run = JobRun(claimed["job"], claimed["attempt"], client, settings, name)
        done = threading.Event()

        def heartbeats() -> None:
            while not done.wait(settings.heartbeat_seconds):
                try:
                    run.beat()
                except Exception:  # a missed beat is retried at the next one
                    log.exception("heartbeat of job %s failed", job_id)

        beating = threading.Thread(target=heartbeats, name=f"heartbeat-{job_id}", daemon=True)
        beating.start()
        try:
            result = handler(run)
            run.check()
            client.succeed(job_id, name, result)
            return "succeeded"
        except (JobCancelledError, JobTakenError):
            return "cancelled"
        except Exception as exc:
            if run.stop.is_set():
                return "cancelled"
            log.exception("job %s failed in phase %s", job_id, run.phase)
            try:
                client.fail(job_id, name, f"{type(exc).__name__}: {exc}", run.phase)
            except JobTakenError:
                return "cancelled"
            return "failed"
        finally:
            done.set()
            beating.join(timeout=5)
    finally:
        client.close()
