"""Jobs: creation, dispatch, the worker state machine, cancel and the reaper.

``queued → running → succeeded | failed | cancelled``. A worker claims a job with ``start``;
heartbeats keep it; the reaper takes a job whose heartbeats stopped and re-queues it (up to
``max_attempts`` deliveries) or fails it. Cancel marks the job and its descendants ``cancelled``
at once; a running worker learns it from its next heartbeat (and from a best-effort revoke).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from datetime import datetime, timedelta
from functools import cache
from typing import Any

from sqlalchemy import BindParameter, Executable, bindparam, func, select, update
from sqlalchemy.orm import Session

from contract.common import Page
from contract.specs import spec_for
from contract.worker import (
    ChildJobCreate,
    Heartbeat,
    HeartbeatAck,
    JobFail,
    JobStart,
    JobSucceed,
)
from service.db.base import Base, utcnow
from service.db.models import Job, KnowledgeBase, KnowledgeBaseEntry, SequenceStep, Task
from service.db.models import Sequence as SequenceRow
from service.errors import Conflict, InvalidInput, NotFound
from service.jobs.kinds import QUEUES, TERMINAL_STATUSES
from service.schemas.jobs import AlignJob, JobOut, TransferJob, TransferMatrixJob, UserJob
from service.schemas.worker import JobStarted
from service.store.context import StoreContext
from service.store.idempotency import IdempotencyKey, find_replay, remember, request_hash
from service.store.pagination import paginate
from service.store.probe import apply_probe, task_record

log = logging.getLogger(__name__)

KNOWN_QUEUES = frozenset(QUEUES.values())
"""The queues ``simknot worker --queues`` can consume; a job sent elsewhere would wait forever."""


def new_job(
    session: Session,
    kind: str,
    spec: dict[str, Any],
    *,
    task_id: int | None = None,
    sequence_id: int | None = None,
    parent_id: int | None = None,
    queue: str | None = None,
) -> Job:
    """Insert a queued job (sent to the broker once the transaction commits)."""
    job = Job(
        kind=kind,
        status="queued",
        queue=queue or QUEUES[kind],
        spec=spec,
        task_id=task_id,
        sequence_id=sequence_id,
        parent_id=parent_id,
        progress=0.0,
        attempts=0,
        cancel_requested=False,
    )
    session.add(job)
    session.flush()
    return job


def dispatch_new_jobs(ctx: StoreContext, jobs: Iterable[Job], resend: bool = False) -> None:
    """Send committed jobs to the broker and record when it took them.

    ``resend``: the reaper's pass, which also moves the time of jobs sent before.
    """
    sent = [job.id for job in jobs if ctx.dispatcher.send(job.id, job.kind, job.queue)]
    if not sent:
        return
    statement = update(Job).where(Job.id.in_(sent), Job.status == "queued")
    if not resend:
        statement = statement.where(Job.dispatched_at.is_(None))
    with ctx.writing() as session:
        session.execute(statement.values(dispatched_at=utcnow()))


def _descendants(session: Session, job_ids: Sequence[int]) -> list[Job]:
    found: list[Job] = []
    frontier = list(job_ids)
    while frontier:
        children = list(session.scalars(select(Job).where(Job.parent_id.in_(frontier))))
        found.extend(children)
        frontier = [child.id for child in children]
    return found


def finish_sequence(
    session: Session, sequence_id: int, status: str, error: str | None, now: datetime
) -> None:
    """Mirror a sequence job's end on its sequence and its unfinished steps."""
    sequence = session.get(SequenceRow, sequence_id)
    if sequence is None or sequence.status in TERMINAL_STATUSES:
        return
    sequence.status = status
    sequence.error = error
    sequence.finished_at = now
    if status == "succeeded":
        return  # the worker reported every step itself
    steps = session.scalars(
        select(SequenceStep).where(
            SequenceStep.sequence_id == sequence_id,
            SequenceStep.status.in_(("queued", "running")),
        )
    )
    for step in steps:
        if status == "failed" and step.status == "running":
            step.status, step.error = "failed", error
        else:
            step.status = "cancelled"
        step.finished_at = now


def cancel_jobs(session: Session, root: Job, now: datetime) -> list[int]:
    """Cancel an active job and its active descendants; the ids to revoke."""
    cancelled = []
    for job in [root, *_descendants(session, [root.id])]:
        if job.status in TERMINAL_STATUSES:
            continue
        job.status = "cancelled"
        job.cancel_requested = True
        job.finished_at = now
        cancelled.append(job.id)
        if job.kind == "sequence" and job.sequence_id is not None and job.parent_id is None:
            finish_sequence(session, job.sequence_id, "cancelled", None, now)
    return cancelled


@cache
def _job_by_id() -> Executable:
    job_id: BindParameter[int] = bindparam("job_id")
    return select(Base.metadata.tables[Job.__tablename__]).where(Job.id == job_id)


def _heartbeat_is_fresh(job: Job, now: datetime, timeout: float) -> bool:
    last = job.heartbeat_at or job.started_at
    return last is not None and now - last < timedelta(seconds=timeout)


def _usable_task(session: Session, task_id: int, field: str) -> Task:
    """The task a job will run (it exists and its spec is valid), or a 422 on ``field``."""
    task = session.get(Task, task_id)
    if task is None:
        raise InvalidInput(field, f"task {task_id} does not exist")
    if task.status == "invalid":
        raise InvalidInput(field, f"task {task.id} is invalid: {task.error}")
    return task


class JobStore:
    """Jobs, for users (read, cancel, submit) and for workers (the state machine)."""

    def __init__(self, ctx: StoreContext) -> None:
        self.ctx = ctx

    # ---- users -------------------------------------------------------------------------

    def get(self, job_id: int) -> JobOut:
        """One job (the most polled read: one cached Core statement, no ORM identity map)."""
        with self.ctx.connection() as connection:
            row = connection.execute(_job_by_id(), {"job_id": job_id}).first()
            if row is None:
                raise NotFound("job", job_id)
            return JobOut.model_validate(row)

    def page(
        self,
        limit: int,
        cursor: str | None,
        *,
        sequence_id: int | None = None,
        parent_id: int | None = None,
        status: str | None = None,
        kind: str | None = None,
    ) -> Page[JobOut]:
        """Jobs in creation order, optionally filtered."""
        statement = select(Job)
        if sequence_id is not None:
            statement = statement.where(Job.sequence_id == sequence_id)
        if parent_id is not None:
            statement = statement.where(Job.parent_id == parent_id)
        if status is not None:
            statement = statement.where(Job.status == status)
        if kind is not None:
            statement = statement.where(Job.kind == kind)
        with self.ctx.reading() as session:
            rows, next_cursor = paginate(session, statement, Job.id, limit, cursor)
            return Page(items=[JobOut.model_validate(j) for j in rows], next_cursor=next_cursor)

    def submit(self, body: UserJob, key: IdempotencyKey | None) -> tuple[JobOut, bool]:
        """Queue a job a user asked for, after checking what it refers to."""
        payload = body.model_dump(mode="json")
        fingerprint = request_hash(payload)
        with self.ctx.writing() as session:
            replayed = find_replay(session, key, "job", fingerprint)
            if replayed is not None:
                return JobOut.model_validate(self._get(session, replayed)), True
            kb_id = getattr(body, "knowledge_base_id", None)
            if kb_id is not None and session.get(KnowledgeBase, kb_id) is None:
                raise InvalidInput("knowledge_base_id", f"knowledge base {kb_id} does not exist")
            if isinstance(body, TransferMatrixJob):
                tasks = [
                    _usable_task(session, task_id, f"task_ids.{i}")
                    for i, task_id in enumerate(body.task_ids)
                ]
                spec: dict[str, Any] = {**payload, "targets": [task_record(t) for t in tasks]}
                task_id = None
            else:
                task = _usable_task(session, body.task_id, "task_id")
                spec, task_id = {**payload, "task": task_record(task)}, task.id
            if isinstance(body, AlignJob):
                entry = session.get(KnowledgeBaseEntry, body.entry_id)
                if entry is None:
                    raise InvalidInput("entry_id", f"entry {body.entry_id} does not exist")
                spec["knowledge_base_id"] = entry.knowledge_base_id
            if isinstance(body, TransferJob) and body.source_entry_id is not None:
                entry = session.get(KnowledgeBaseEntry, body.source_entry_id)
                if entry is None or entry.knowledge_base_id != body.knowledge_base_id:
                    raise InvalidInput(
                        "source_entry_id",
                        f"entry {body.source_entry_id} is not in knowledge base "
                        f"{body.knowledge_base_id}",
                    )
                if body.method != "simknot":
                    raise InvalidInput("source_entry_id", "only method simknot takes a source")
            job = new_job(session, body.kind, spec_for(body.kind, spec), task_id=task_id)
            remember(session, key, "job", fingerprint, job.id)
            out = JobOut.model_validate(job)
        dispatch_new_jobs(self.ctx, [job])
        return out, False

    def cancel(self, job_id: int) -> JobOut:
        """Cancel a queued or running job and its children (a cancelled one stays so)."""
        with self.ctx.writing() as session:
            job = self._get(session, job_id)
            if job.status in ("succeeded", "failed"):
                raise Conflict(f"job {job_id} already {job.status}; there is nothing to cancel")
            revoke = cancel_jobs(session, job, utcnow())
            out = JobOut.model_validate(job)
        for cancelled_id in revoke:
            self.ctx.dispatcher.revoke(cancelled_id)
        return out

    # ---- workers -----------------------------------------------------------------------

    def start(self, job_id: int, body: JobStart) -> JobStarted:
        """Claim a job for ``body.worker``.

        A queued job is taken; a running one only by the worker that holds it (a restart) or
        once its heartbeats have stopped (a redelivery). Anything else is a 409 and the worker
        should drop the message.
        """
        now = utcnow()
        with self.ctx.writing() as session:
            job = self._get(session, job_id, for_update=True)
            if job.status in TERMINAL_STATUSES:
                raise Conflict(f"job {job_id} is {job.status}; drop it")
            timeout = self.ctx.settings.heartbeat_timeout_seconds
            if (
                job.status == "running"
                and job.worker != body.worker
                and _heartbeat_is_fresh(job, now, timeout)
            ):
                raise Conflict(f"job {job_id} is running on {job.worker}, which is alive")
            job.status = "running"
            job.attempts += 1
            job.worker = body.worker
            job.started_at = job.started_at or now
            job.heartbeat_at = now
            job.dispatched_at = job.dispatched_at or now
            if job.kind == "sequence" and job.sequence_id is not None:
                sequence = session.get(SequenceRow, job.sequence_id)
                if sequence is not None and sequence.status == "queued":
                    sequence.status = "running"
                    sequence.started_at = now
            return JobStarted(job=JobOut.model_validate(job), attempt=job.attempts)

    def heartbeat(self, job_id: int, body: Heartbeat) -> HeartbeatAck:
        """Record liveness and progress; tells a worker whose job was cancelled to stop."""
        with self.ctx.writing() as session:
            job = self._get(session, job_id, for_update=True)
            if job.status == "cancelled":
                return HeartbeatAck(status=job.status, cancel_requested=True)
            if job.status != "running" or job.worker != body.worker:
                raise Conflict(
                    f"job {job_id} is not running on {body.worker} (status {job.status}, "
                    f"worker {job.worker}); stop working on it"
                )
            job.heartbeat_at = utcnow()
            if body.progress is not None:
                job.progress = body.progress
            if body.phase is not None:
                job.phase = body.phase
            return HeartbeatAck(status=job.status, cancel_requested=job.cancel_requested)

    def succeed(self, job_id: int, body: JobSucceed) -> JobOut:
        """Mark a job succeeded with its result; the same post again is a no-op."""
        now = utcnow()
        with self.ctx.writing() as session:
            job = self._get(session, job_id, for_update=True)
            if job.status == "succeeded" and job.result == body.result:
                return JobOut.model_validate(job)
            if job.status != "running":
                raise Conflict(f"job {job_id} is {job.status}; it cannot succeed now")
            self._check_holder(job, body.worker)
            if job.kind == "probe":
                self._apply_probe(session, job, body.result)
            job.status = "succeeded"
            job.result = body.result
            job.progress = 1.0
            job.finished_at = now
            if job.kind == "sequence" and job.sequence_id is not None and job.parent_id is None:
                finish_sequence(session, job.sequence_id, "succeeded", None, now)
            return JobOut.model_validate(job)

    def fail(self, job_id: int, body: JobFail) -> JobOut:
        """Mark a job failed with the exception's message and phase; repeats are no-ops."""
        now = utcnow()
        error = f"{body.phase}: {body.error}" if body.phase else body.error
        with self.ctx.writing() as session:
            job = self._get(session, job_id, for_update=True)
            if job.status == "failed" and job.error == error:
                return JobOut.model_validate(job)
            if job.status != "running":
                raise Conflict(f"job {job_id} is {job.status}; it cannot fail now")
            self._check_holder(job, body.worker)
            job.status = "failed"
            job.error = error
            job.phase = body.phase or job.phase
            job.finished_at = now
            if job.kind == "probe" and job.task_id is not None:
                task = session.get(Task, job.task_id)
                if task is not None and task.status == "probing":
                    task.status, task.error = "invalid", body.error
            if job.kind == "sequence" and job.sequence_id is not None and job.parent_id is None:
                finish_sequence(session, job.sequence_id, "failed", error, now)
            return JobOut.model_validate(job)

    def create_child(self, body: ChildJobCreate, key: IdempotencyKey) -> tuple[JobOut, bool]:
        """Fan out a job under a running parent (same sequence); keyed, so replays dedupe.

        Raises:
            InvalidInput: ``queue`` is none of ``KNOWN_QUEUES``.
        """
        if body.queue is not None and body.queue not in KNOWN_QUEUES:
            known = ", ".join(sorted(KNOWN_QUEUES))
            raise InvalidInput("queue", f"{body.queue!r} is not a queue workers consume ({known})")
        fingerprint = request_hash(body.model_dump(mode="json"))
        with self.ctx.writing() as session:
            replayed = find_replay(session, key, "job", fingerprint)
            if replayed is not None:
                return JobOut.model_validate(self._get(session, replayed)), True
            parent = session.get(Job, body.parent_id)
            if parent is None:
                raise InvalidInput("parent_id", f"job {body.parent_id} does not exist")
            if parent.status != "running":
                raise Conflict(f"parent job {parent.id} is {parent.status}, not running")
            job = new_job(
                session,
                body.kind,
                body.spec,
                task_id=body.task_id,
                sequence_id=parent.sequence_id,
                parent_id=parent.id,
                queue=body.queue,
            )
            remember(session, key, "job", fingerprint, job.id)
            out = JobOut.model_validate(job)
        dispatch_new_jobs(self.ctx, [job])
        return out, False

    # ---- the reaper --------------------------------------------------------------------

    def reap(self, now: datetime | None = None) -> dict[str, int]:
        """Take running jobs whose heartbeats stopped, and resend jobs the broker never took.

        A stale job is re-queued, or failed after ``max_attempts`` deliveries.

        Returns:
            How many jobs were re-queued, failed and re-sent.
        """
        now = now or utcnow()
        settings = self.ctx.settings
        cutoff = now - timedelta(seconds=settings.heartbeat_timeout_seconds)
        requeued, failed = [], 0
        with self.ctx.writing() as session:
            stale = session.scalars(
                select(Job)
                .where(
                    Job.status == "running",
                    func.coalesce(Job.heartbeat_at, Job.started_at) < cutoff,
                )
                .with_for_update(skip_locked=True)
            ).all()
            for job in stale:
                silent = int((now - (job.heartbeat_at or job.started_at or now)).total_seconds())
                if job.attempts >= settings.max_attempts:
                    job.status = "failed"
                    job.error = (
                        f"worker lost: {job.worker} sent no heartbeat for {silent} s "
                        f"(delivery {job.attempts} of {settings.max_attempts})"
                    )
                    job.finished_at = now
                    failed += 1
                    if job.kind == "sequence" and job.sequence_id is not None:
                        finish_sequence(session, job.sequence_id, "failed", job.error, now)
                else:
                    log.warning("re-queueing job %s: no heartbeat for %s s", job.id, silent)
                    job.status = "queued"
                    job.worker = None
                    job.dispatched_at = None
                    requeued.append(job)
        grace = now - timedelta(seconds=5)
        lost = now - timedelta(seconds=settings.redispatch_seconds)
        with self.ctx.reading() as session:
            unsent = session.scalars(
                select(Job).where(
                    Job.status == "queued",
                    (Job.dispatched_at.is_(None) & (Job.created_at < grace))
                    | (Job.dispatched_at < lost),
                )
            ).all()
        requeued_ids = {job.id for job in requeued}
        unsent = [job for job in unsent if job.id not in requeued_ids]
        dispatch_new_jobs(self.ctx, [*requeued, *unsent], resend=True)
        return {"requeued": len(requeued), "failed": failed, "resent": len(unsent)}

    def counts_by_status(self) -> dict[str, int]:
        """How many jobs are in each status (for ``/metrics``)."""
        with self.ctx.reading() as session:
            rows = session.execute(select(Job.status, func.count()).group_by(Job.status))
            return {status: count for status, count in rows}

    def queue_depths(self) -> dict[str, int]:
        """Queued jobs per queue (for ``/metrics``)."""
        with self.ctx.reading() as session:
            rows = session.execute(
                select(Job.queue, func.count()).where(Job.status == "queued").group_by(Job.queue)
            )
            return {queue: count for queue, count in rows}

    # ---- helpers -----------------------------------------------------------------------

    @staticmethod
    def _check_holder(job: Job, worker: str | None) -> None:
        if worker is not None and worker != job.worker:
            raise Conflict(
                f"job {job.id} is held by {job.worker}, not {worker}; stop working on it"
            )

    @staticmethod
    def _get(session: Session, job_id: int, for_update: bool = False) -> Job:
        job = session.get(Job, job_id, with_for_update=for_update)
        if job is None:
            raise NotFound("job", job_id)
        return job

    @staticmethod
    def _apply_probe(session: Session, job: Job, result: dict[str, Any]) -> None:
        for field in ("observation_space", "action_space"):
            if not isinstance(result.get(field), dict) or "kind" not in result[field]:
                raise InvalidInput(f"result.{field}", "a probe result needs {kind, shape, ...}")
        task = session.get(Task, job.task_id) if job.task_id is not None else None
        if task is not None:
            apply_probe(task, result)
