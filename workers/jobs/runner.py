"""Running one job: claim, heartbeats (which carry cancellation), result or failure.

A job stops at the next stop check of the core's loops (see ``workers.core.stopping``: at
most ``POLL_SECONDS`` apart) once ``JobRun.should_stop`` says so, which it does when

* a heartbeat answers ``cancel_requested`` or 409 (cancelled, or taken by another worker):
  the job ends ``cancelled`` here and nothing more is posted for it;
* the job that runs it inline (a fan-out parent) was told to stop;
* this worker process is shutting down (``request_shutdown``, on SIGTERM): the job ends
  ``interrupted`` and nothing is posted either; its heartbeats stop, so the service's reaper
  re-queues it after ``heartbeat_timeout_seconds`` (or fails it after ``max_attempts``
  deliveries), exactly as for a worker that died.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from contract.specs import Spec
from workers.client import JobTakenError, ServiceClient
from workers.settings import WorkerSettings

log = logging.getLogger(__name__)

SpecT = TypeVar("SpecT", bound=Spec)

SHUTDOWN_JOIN_SECONDS = 0.5
"""How long a stopping process waits for a heartbeat in flight (the service may be gone)."""

_shutdown = threading.Event()
"""Set by ``request_shutdown`` (SIGTERM in a pool process): every job here must stop."""
_running: list[int] = []
"""Ids of the jobs this process runs now (more than one: a fan-out parent runs a child)."""


class JobCancelledError(Exception):
    """The service said to stop (the job was cancelled, or taken from this worker)."""


class WorkerShutdownError(JobCancelledError):
    """This worker process is stopping: the job is left to the service's reaper."""


def request_shutdown() -> None:
    """Stop every job of this process at its next stop check, reporting none of them."""
    _shutdown.set()


def shutting_down() -> bool:
    """Whether ``request_shutdown`` was called in this process."""
    return _shutdown.is_set()


def running_jobs() -> list[int]:
    """The jobs this process runs now, outermost first."""
    return list(_running)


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
    """Set when the service said to stop this job."""
    parent: JobRun | None = None
    """The job running this one inline (a fan-out parent): its stop stops this one too."""

    @property
    def id(self) -> int:
        """The job's id."""
        job_id: int = self.job["id"]
        return job_id

    @property
    def spec(self) -> dict[str, Any]:
        """What to do, as stored (``spec_as`` reads it typed)."""
        spec: dict[str, Any] = self.job["spec"]
        return spec

    def spec_as(self, model: type[SpecT]) -> SpecT:
        """The spec as its kind's contract model (``contract.specs``).

        Raises:
            pydantic.ValidationError: the stored spec is not one of that kind.
        """
        return model.model_validate(self.job["spec"])

    def scratch(self, name: str) -> Path:
        """A folder of this job's own in the worker's cache (made if missing)."""
        path = self.settings.resolved_cache_dir() / "jobs" / str(self.id) / name
        path.mkdir(parents=True, exist_ok=True)
        return path

    def report(self, phase: str | None = None, progress: float | None = None) -> None:
        """Remember the phase and progress (the next heartbeat sends them)."""
        if phase is not None:
            self.phase = phase
        if progress is not None:
            self.progress = min(max(progress, 0.0), 1.0)

    def should_stop(self) -> bool:
        """The cooperative check the core's loops call (cheap: no I/O)."""
        return (
            self.stop.is_set()
            or shutting_down()
            or (self.parent is not None and self.parent.should_stop())
        )

    def check(self) -> None:
        """Raise if the job must stop: ``WorkerShutdownError`` or ``JobCancelledError``."""
        if shutting_down():
            raise WorkerShutdownError(f"job {self.id} interrupted: the worker is stopping")
        if self.should_stop():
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


def run_job(
    job_id: int, handler: Handler, settings: WorkerSettings, parent: JobRun | None = None
) -> str:
    """Claim ``job_id``, run ``handler`` with heartbeats, and report how it ended.

    Args:
        job_id: The job.
        handler: What its kind does.
        settings: This worker's settings.
        parent: The job that runs this one inline, if any (its stop stops this one).

    Returns:
        ``succeeded``, ``failed``, ``cancelled``, ``dropped`` (the service refused the
        claim: the job ended or another live worker holds it) or ``interrupted`` (this
        process is shutting down: the job is left running for the reaper).
    """
    if shutting_down():
        return "interrupted"  # not claimed: the job stays queued for another worker
    client = ServiceClient(settings.api_url, settings.token())
    name = worker_name()
    try:
        try:
            claimed = client.start(job_id, name)
        except JobTakenError as exc:
            log.info("dropping job %s: %s", job_id, exc.detail)
            return "dropped"
        run = JobRun(claimed["job"], claimed["attempt"], client, settings, name, parent=parent)
        _running.append(job_id)
        try:
            return _run_with_heartbeats(run, handler)
        finally:
            _running.remove(job_id)
    finally:
        client.close()


def _run_with_heartbeats(run: JobRun, handler: Handler) -> str:
    """``handler(run)`` while a thread beats; the outcome, posted unless it was stopped."""
    done = threading.Event()

    def heartbeats() -> None:
        # A stopping process beats no more: the service must see the job go silent.
        while not done.wait(run.settings.heartbeat_seconds) and not shutting_down():
            try:
                run.beat()
            except Exception:  # a missed beat is retried at the next one
                log.exception("heartbeat of job %s failed", run.id)

    beating = threading.Thread(target=heartbeats, name=f"heartbeat-{run.id}", daemon=True)
    beating.start()
    try:
        result = handler(run)
        run.check()
        run.client.succeed(run.id, run.worker, result)
        return "succeeded"
    except WorkerShutdownError:
        return _interrupted(run)
    except (JobCancelledError, JobTakenError):
        return "cancelled"
    except Exception as exc:  # StoppedError from the core included
        if shutting_down():
            return _interrupted(run)
        if run.should_stop():
            return "cancelled"
        log.exception("job %s failed in phase %s", run.id, run.phase)
        try:
            run.client.fail(run.id, run.worker, f"{type(exc).__name__}: {exc}", run.phase)
        except JobTakenError:
            return "cancelled"
        return "failed"
    finally:
        done.set()
        beating.join(timeout=SHUTDOWN_JOIN_SECONDS if shutting_down() else 5)


def _interrupted(run: JobRun) -> str:
    log.warning(
        "job %s interrupted in phase %s: the worker is stopping; the service re-queues it "
        "once its heartbeats are missed",
        run.id,
        run.phase,
    )
    return "interrupted"
