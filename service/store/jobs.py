"""Jobs: creation, dispatch, the worker state machine, cancel and the reaper.

``queued → running → succeeded | failed | cancelled``. A worker claims a job with ``start``;
heartbeats keep it; the reaper takes a job whose heartbeats stopped and re-queues it (up to
``max_attempts`` deliveries) or fails it. Cancel marks the job and its descendants ``cancelled``
at once; a running worker learns it from its next heartbeat (and from a best-effort revoke).

Every transition also writes one ``job_events`` row in the same transaction (``record_event``):
the job's history, read by ``GET /jobs/{id}/events``.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from datetime import datetime, timedelta
from functools import cache
from typing import Any

from sqlalchemy import BindParameter, Executable, bindparam, func, insert, select, update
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
from service.db.models import (
    Job,
    JobEvent,
    KnowledgeBase,
    KnowledgeBaseEntry,
    SequenceStep,
    Task,
)
from service.db.models import Sequence as SequenceRow
from service.errors import Conflict, InvalidInput, NotFound
from service.jobs.kinds import QUEUES, TERMINAL_STATUSES
from service.schemas.jobs import (
    AlignJob,
    JobEventOut,
    JobOut,
    TransferJob,
    TransferMatrixJob,
    UserJob,
)
from service.schemas.worker import JobStarted
from service.settings import Settings
from service.store.context import StoreContext
from service.store.idempotency import IdempotencyKey, find_replay, remember, request_hash
from service.store.pagination import paginate
from service.store.probe import apply_probe, task_record

log = logging.getLogger(__name__)

KNOWN_QUEUES = frozenset(QUEUES.values())
"""The queues ``simknot worker --queues`` can consume; a job sent elsewhere would wait forever."""

EVENT_ERROR_CHARS = 1000
"""How much of an error message a ``failed`` event keeps (the job's ``error`` keeps it all)."""


def record_event(
    session: Session, job_id: int, event: str, at: datetime | None = None, **detail: Any
) -> None:
    """Add one event to a job's history, in the caller's transaction (one INSERT at flush)."""
    session.add(JobEvent(job_id=job_id, event=event, at=at or utcnow(), detail=detail))


def _clip(error: str) -> str:
    if len(error) <= EVENT_ERROR_CHARS:
        return error
    return error[: EVENT_ERROR_CHARS - 1] + "…"


def job_out(job: Any, timeout: float, now: datetime | None = None) -> JobOut:
    """A job (ORM object or row) as the API shows it, with its heartbeat age and stale flag.

    Both are computed here, on the service's clock: a ``running`` job's age counts from its
    last heartbeat (or its start, before the first), and it is ``stale`` once that age exceeds
    ``timeout`` (the reaper's test); other jobs have no age and are never stale.
    """
    out = JobOut.model_validate(job)
    last = out.heartbeat_at or out.started_at
    if out.status == "running" and last is not None:
        age = max(0.0, ((now or utcnow()) - last).total_seconds())
        out.heartbeat_age_seconds = round(age, 3)
        out.stale = age > timeout
    return out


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
    """Insert a queued job (sent to the broker once the transaction commits) and its event."""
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
    record_event(
        session,
        job.id,
        "queued",
        at=job.created_at,
        kind=kind,
        queue=job.queue,
        parent_id=parent_id,
    )
    return job


def dispatch_new_jobs(ctx: StoreContext, jobs: Iterable[Job], resend: bool = False) -> None:
    """Send committed jobs to the broker and record when it took them.

    Each job the broker took that is still queued gets a ``dispatched`` event (one INSERT for
    all of them). ``resend``: the reaper's pass, which also moves the time of jobs sent before
    (their events say ``resend``).
    """
    sent = [job.id for job in jobs if ctx.dispatcher.send(job.id, job.kind, job.queue)]
    if not sent:
        return
    now = utcnow()
    statement = update(Job).where(Job.id.in_(sent), Job.status == "queued")
    if not resend:
        statement = statement.where(Job.dispatched_at.is_(None))
    detail: dict[str, Any] = {"resend": True} if resend else {}
    with ctx.writing() as session:
        taken = session.scalars(statement.values(dispatched_at=now).returning(Job.id)).all()
        if taken:
            events = [
                {"job_id": job_id, "at": now, "event": "dispatched", "detail": detail}
                for job_id in sorted(taken)
            ]
            session.execute(insert(JobEvent), events)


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
    """Cancel an active job and its active descendants; the ids to revoke.

    Events: ``cancel_requested`` on ``root`` (if it is still active), then ``cancelled`` on
    each job this moves to ``cancelled``, saying the status it left and whose cancel took it.
    """
    cancelled = []
    if root.status not in TERMINAL_STATUSES:
        record_event(session, root.id, "cancel_requested", at=now, status=root.status)
    for job in [root, *_descendants(session, [root.id])]:
        if job.status in TERMINAL_STATUSES:
            continue
        record_event(session, job.id, "cancelled", at=now, from_status=job.status, with_job=root.id)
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


def _take_silent_job(session: Session, job: Job, now: datetime, settings: Settings) -> bool:
    """The reaper's verdict on a running job whose heartbeats stopped; ``True``: re-queued.

    It goes back to ``queued`` (a ``requeued`` event) while it has had fewer than
    ``max_attempts`` deliveries, and is ``failed`` (a ``failed`` event) otherwise; both events
    give the reason and the delivery number.
    """
    silent = int((now - (job.heartbeat_at or job.started_at or now)).total_seconds())
    reason = f"no heartbeat for {silent} s"
    if job.attempts >= settings.max_attempts:
        job.status = "failed"
        job.error = (
            f"worker lost: {job.worker} sent {reason} "
            f"(delivery {job.attempts} of {settings.max_attempts})"
        )
        job.finished_at = now
        record_event(
            session,
            job.id,
            "failed",
            at=now,
            error=_clip(job.error),
            reason=reason,
            attempt=job.attempts,
            worker=job.worker,
        )
        if job.kind == "sequence" and job.sequence_id is not None:
            finish_sequence(session, job.sequence_id, "failed", job.error, now)
        return False
    log.warning("re-queueing job %s: %s", job.id, reason)
    record_event(
        session,
        job.id,
        "requeued",
        at=now,
        reason=reason,
        attempt=job.attempts,
        worker=job.worker,
    )
    job.status = "queued"
    job.worker = None
    job.dispatched_at = None
    return True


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
            return self._out(row)

    def page(
        self,
        limit: int,
        cursor: str | None,
        *,
        sequence_id: int | None = None,
        parent_id: int | None = None,
        status: str | None = None,
        kind: str | None = None,
        worker: str | None = None,
    ) -> Page[JobOut]:
        """Jobs in creation order, optionally filtered (``worker``: the exact name)."""
        statement = select(Job)
        if sequence_id is not None:
            statement = statement.where(Job.sequence_id == sequence_id)
        if parent_id is not None:
            statement = statement.where(Job.parent_id == parent_id)
        if status is not None:
            statement = statement.where(Job.status == status)
        if kind is not None:
            statement = statement.where(Job.kind == kind)
        if worker is not None:
            statement = statement.where(Job.worker == worker)
        now = utcnow()
        with self.ctx.reading() as session:
            rows, next_cursor = paginate(session, statement, Job.id, limit, cursor)
            return Page(items=[self._out(j, now) for j in rows], next_cursor=next_cursor)

    def events(self, job_id: int, limit: int, cursor: str | None) -> Page[JobEventOut]:
        """A job's history, oldest first (a 404 for an unknown job)."""
        statement = select(JobEvent).where(JobEvent.job_id == job_id)
        with self.ctx.reading() as session:
            if session.scalar(select(Job.id).where(Job.id == job_id)) is None:
                raise NotFound("job", job_id)
            rows, next_cursor = paginate(session, statement, JobEvent.id, limit, cursor)
            return Page(
                items=[JobEventOut.model_validate(e) for e in rows], next_cursor=next_cursor
            )

    def submit(self, body: UserJob, key: IdempotencyKey | None) -> tuple[JobOut, bool]:
        """Queue a job a user asked for, after checking what it refers to."""
        payload = body.model_dump(mode="json")
        fingerprint = request_hash(payload)
        with self.ctx.writing() as session:
            replayed = find_replay(session, key, "job", fingerprint)
            if replayed is not None:
                return self._out(self._get(session, replayed)), True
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
            out = self._out(job)
        dispatch_new_jobs(self.ctx, [job])
        return out, False

    def cancel(self, job_id: int) -> JobOut:
        """Cancel a queued or running job and its children (a cancelled one stays so)."""
        with self.ctx.writing() as session:
            job = self._get(session, job_id)
            if job.status in ("succeeded", "failed"):
                raise Conflict(f"job {job_id} already {job.status}; there is nothing to cancel")
            revoke = cancel_jobs(session, job, utcnow())
            out = self._out(job)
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
            record_event(
                session, job.id, "started", at=now, worker=body.worker, attempt=job.attempts
            )
            return JobStarted(job=self._out(job, now), attempt=job.attempts)

    def heartbeat(self, job_id: int, body: Heartbeat) -> HeartbeatAck:
        """Record liveness and progress; tells a worker whose job was cancelled to stop.

        A ``phase`` event is recorded only when the heartbeat changes the job's phase.
        """
        with self.ctx.writing() as session:
            job = self._get(session, job_id, for_update=True)
            if job.status == "cancelled":
                return HeartbeatAck(status=job.status, cancel_requested=True)
            if job.status != "running" or job.worker != body.worker:
                raise Conflict(
                    f"job {job_id} is not running on {body.worker} (status {job.status}, "
                    f"worker {job.worker}); stop working on it"
                )
            now = utcnow()
            job.heartbeat_at = now
            if body.progress is not None:
                job.progress = body.progress
            if body.phase is not None and body.phase != job.phase:
                job.phase = body.phase
                record_event(
                    session, job.id, "phase", at=now, phase=body.phase, progress=job.progress
                )
            return HeartbeatAck(status=job.status, cancel_requested=job.cancel_requested)

    def succeed(self, job_id: int, body: JobSucceed) -> JobOut:
        """Mark a job succeeded with its result; the same post again is a no-op."""
        now = utcnow()
        with self.ctx.writing() as session:
            job = self._get(session, job_id, for_update=True)
            if job.status == "succeeded" and job.result == body.result:
                return self._out(job)
            if job.status != "running":
                raise Conflict(f"job {job_id} is {job.status}; it cannot succeed now")
            self._check_holder(job, body.worker)
            if job.kind == "probe":
                self._apply_probe(session, job, body.result)
            job.status = "succeeded"
            job.result = body.result
            job.progress = 1.0
            job.finished_at = now
            record_event(session, job.id, "succeeded", at=now, worker=job.worker)
            if job.kind == "sequence" and job.sequence_id is not None and job.parent_id is None:
                finish_sequence(session, job.sequence_id, "succeeded", None, now)
            return self._out(job)

    def fail(self, job_id: int, body: JobFail) -> JobOut:
        """Mark a job failed with the exception's message and phase; repeats are no-ops."""
        now = utcnow()
        error = f"{body.phase}: {body.error}" if body.phase else body.error
        with self.ctx.writing() as session:
            job = self._get(session, job_id, for_update=True)
            if job.status == "failed" and job.error == error:
                return self._out(job)
            if job.status != "running":
                raise Conflict(f"job {job_id} is {job.status}; it cannot fail now")
            self._check_holder(job, body.worker)
            job.status = "failed"
            job.error = error
            job.phase = body.phase or job.phase
            job.finished_at = now
            record_event(
                session,
                job.id,
                "failed",
                at=now,
                error=_clip(error),
                phase=body.phase,
                worker=job.worker,
            )
            if job.kind == "probe" and job.task_id is not None:
                task = session.get(Task, job.task_id)
                if task is not None and task.status == "probing":
                    task.status, task.error = "invalid", body.error
            if job.kind == "sequence" and job.sequence_id is not None and job.parent_id is None:
                finish_sequence(session, job.sequence_id, "failed", error, now)
            return self._out(job)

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
                return self._out(self._get(session, replayed)), True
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
            out = self._out(job)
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
                if _take_silent_job(session, job, now, settings):
                    requeued.append(job)
                else:
                    failed += 1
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

    def _out(self, job: Any, now: datetime | None = None) -> JobOut:
        """``job_out`` with this app's heartbeat timeout."""
        return job_out(job, self.ctx.settings.heartbeat_timeout_seconds, now)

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
