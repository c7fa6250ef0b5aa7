"""Lifelong sequences: submission, reads, cancel, and the steps workers fill in.

A submission registers its inline tasks and makes its knowledge base, steps, similarity matrix
and sequence job in one transaction.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from sqlalchemy import ColumnElement, Numeric, case, cast, func, select
from sqlalchemy.orm import Session

from contract.common import Page
from contract.specs import spec_for
from contract.worker import (
    StepUpdate,
)
from service.db.base import utcnow
from service.db.models import (
    Artifact,
    Job,
    KnowledgeBase,
    KnowledgeBaseEntry,
    Sequence,
    SequenceStep,
    SimilarityMatrix,
    SimilarityRow,
    Task,
)
from service.errors import Conflict, InvalidInput, NotFound
from service.jobs.kinds import TERMINAL_STATUSES
from service.schemas.artifacts import ArtifactOut
from service.schemas.sequences import (
    SequenceCreate,
    SequenceCreated,
    SequenceOut,
    SequenceSummary,
    StepOut,
)
from service.store.context import StoreContext
from service.store.idempotency import IdempotencyKey, find_replay, remember, request_hash
from service.store.jobs import cancel_jobs, dispatch_new_jobs, finish_sequence, new_job
from service.store.knowledge import get_knowledge_base
from service.store.pagination import paginate
from service.store.probe import task_record
from service.store.similarity import RowScores, sequence_rows, write_row
from service.store.tasks import add_task


def _sequence_job(session: Session, sequence_id: int) -> Job | None:
    return session.scalar(
        select(Job)
        .where(Job.sequence_id == sequence_id, Job.kind == "sequence", Job.parent_id.is_(None))
        .order_by(Job.id)
        .limit(1)
    )


def _matrix_id(session: Session, sequence_id: int) -> int | None:
    return session.scalar(
        select(SimilarityMatrix.id).where(SimilarityMatrix.sequence_id == sequence_id)
    )


def _steps(session: Session, sequence_id: int) -> list[SequenceStep]:
    return list(
        session.scalars(
            select(SequenceStep)
            .where(SequenceStep.sequence_id == sequence_id)
            .order_by(SequenceStep.position)
        )
    )


def step_out(step: SequenceStep, row: RowScores, task_name: str) -> StepOut:
    """A step's body, with ``row`` (its row of the sequence's matrix) as its similarity."""
    return StepOut(
        position=step.position,
        task_id=step.task_id,
        task_name=task_name,
        status=step.status,
        phase=step.phase,
        job_id=step.job_id,
        source_entry_id=step.source_entry_id,
        entry_id=step.entry_id,
        similarity=row.scores,
        similarity_details=row.details,
        total_reward_ratio=step.total_reward_ratio,
        metrics=step.metrics,
        error=step.error,
        started_at=step.started_at,
        finished_at=step.finished_at,
    )


def sequence_out(session: Session, sequence: Sequence) -> SequenceOut:
    """The full body of a sequence (its steps' similarity in one query)."""
    job = _sequence_job(session, sequence.id)
    rows = sequence_rows(session, sequence.id)
    steps = _steps(session, sequence.id)
    names = dict(
        session.execute(
            select(Task.id, Task.name).where(Task.id.in_({s.task_id for s in steps}))
        ).all()
    )
    return SequenceOut(
        id=sequence.id,
        name=sequence.name,
        knowledge_base_id=sequence.knowledge_base_id,
        method=sequence.method,
        budget=sequence.budget,
        seeds=sequence.seeds,
        options=sequence.options,
        status=sequence.status,
        error=sequence.error,
        job_id=job.id if job else None,
        similarity_matrix_id=_matrix_id(session, sequence.id),
        steps=[
            step_out(step, rows.get(step.position, RowScores()), names[step.task_id])
            for step in steps
        ],
        created_at=sequence.created_at,
        started_at=sequence.started_at,
        finished_at=sequence.finished_at,
    )


@dataclass
class _StepTotals:
    """What a summary shows of one sequence's steps."""

    n_tasks: int = 0
    steps_done: int = 0
    total_reward_ratio_sum: float | None = None
    current_step: int | None = None
    task_names: list[str] = dataclasses.field(default_factory=list)


def _ratio_sum(session: Session) -> ColumnElement[float | None]:
    """``SUM`` of the steps' Eq. 6.1 ratios that neither database refuses.

    PostgreSQL raises on a ``float8`` sum that overflows (any worker may send ratios near the
    largest float), so it sums them as ``numeric``; SQLite's float sum just becomes infinite.
    """
    ratio = SequenceStep.total_reward_ratio
    if session.get_bind().dialect.name == "postgresql":
        return func.sum(cast(ratio, Numeric(asdecimal=False)))
    return func.sum(ratio)


def _finite(value: Any) -> float | None:
    """``value`` as a finite float; ``None`` for ``None`` or a sum that overflowed."""
    if value is None:
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _step_totals(session: Session, sequence_ids: list[int]) -> dict[int, _StepTotals]:
    """The step totals of each sequence (one grouped query, and one for the task names)."""
    done = func.sum(case((SequenceStep.status == "succeeded", 1), else_=0))
    running = func.min(case((SequenceStep.status == "running", SequenceStep.position)))
    grouped = session.execute(
        select(
            SequenceStep.sequence_id, func.count(), done, _ratio_sum(session), running,
        )
        .where(SequenceStep.sequence_id.in_(sequence_ids))
        .group_by(SequenceStep.sequence_id)
    )  # fmt: skip
    totals = {
        sequence_id: _StepTotals(
            n_tasks=int(count),
            steps_done=int(succeeded or 0),
            total_reward_ratio_sum=_finite(ratios),
            current_step=None if position is None else int(position),
        )
        for sequence_id, count, succeeded, ratios, position in grouped
    }
    names = session.execute(
        select(SequenceStep.sequence_id, Task.name)
        .join(Task, Task.id == SequenceStep.task_id)
        .where(SequenceStep.sequence_id.in_(sequence_ids))
        .order_by(SequenceStep.sequence_id, SequenceStep.position)
    )
    for sequence_id, name in names:
        totals.setdefault(sequence_id, _StepTotals()).task_names.append(name)
    return totals


def _job_progress(session: Session, sequence_ids: list[int]) -> dict[int, float]:
    """Each sequence's job's progress (the first ``sequence`` job, as :func:`_sequence_job`)."""
    rows = session.execute(
        select(Job.sequence_id, Job.progress)
        .where(Job.sequence_id.in_(sequence_ids), Job.kind == "sequence", Job.parent_id.is_(None))
        .order_by(Job.id)
    )
    progress: dict[int, float] = {}
    for sequence_id, value in rows:
        if sequence_id is not None:
            progress.setdefault(sequence_id, float(value or 0.0))
    return progress


def _progress(status: str, job_progress: float | None, totals: _StepTotals) -> float:
    """1.0 once succeeded; else the job's progress if it reported one; else the steps done."""
    if status == "succeeded":
        return 1.0
    if job_progress:
        return min(max(job_progress, 0.0), 1.0)
    if totals.n_tasks == 0:
        return 0.0
    return min(totals.steps_done / totals.n_tasks, 1.0)


def sequence_summaries(session: Session, sequences: list[Sequence]) -> list[SequenceSummary]:
    """Summaries of a page of sequences, in a fixed number of queries (none per sequence)."""
    ids = [sequence.id for sequence in sequences]
    totals = _step_totals(session, ids) if ids else {}
    progress = _job_progress(session, ids) if ids else {}
    summaries = []
    for sequence in sequences:
        steps = totals.get(sequence.id, _StepTotals())
        summaries.append(
            SequenceSummary(
                id=sequence.id,
                name=sequence.name,
                knowledge_base_id=sequence.knowledge_base_id,
                method=sequence.method,
                status=sequence.status,
                created_at=sequence.created_at,
                finished_at=sequence.finished_at,
                n_tasks=steps.n_tasks,
                task_names=steps.task_names,
                steps_done=steps.steps_done,
                progress=_progress(sequence.status, progress.get(sequence.id), steps),
                total_reward_ratio_sum=steps.total_reward_ratio_sum,
                current_step=steps.current_step,
            )
        )
    return summaries


def _knowledge_base_for(session: Session, body: SequenceCreate) -> KnowledgeBase:
    """The sequence's knowledge base: the one it names, or a new, empty one."""
    if body.knowledge_base_id is None:
        kb = KnowledgeBase(name=body.name, description=f"made for sequence {body.name!r}")
        session.add(kb)
        session.flush()
        return kb
    try:
        return get_knowledge_base(session, body.knowledge_base_id)
    except NotFound as exc:
        raise InvalidInput("knowledge_base_id", exc.detail) from exc


def _options(body: SequenceCreate) -> dict[str, Any]:
    return {
        "baseline": body.baseline,
        "guard": body.guard,
        "discrete_similarity": body.discrete_similarity,
        "concurrent_baseline": body.concurrent_baseline,
        "reuse_baselines": body.reuse_baselines,
    }


def _sequence_rows(
    session: Session, body: SequenceCreate, kb: KnowledgeBase, tasks: list[Task]
) -> tuple[Sequence, SimilarityMatrix]:
    """The sequence, its matrix, and one step and one matrix row per task."""
    sequence = Sequence(
        name=body.name, knowledge_base_id=kb.id, method=body.method, budget=body.budget,
        seeds=body.seeds, options=_options(body), status="queued",
    )  # fmt: skip
    session.add(sequence)
    session.flush()
    matrix = SimilarityMatrix(name=f"sequence {sequence.id}: {body.name}", sequence_id=sequence.id)
    session.add(matrix)
    session.flush()
    for position, task in enumerate(tasks):
        session.add(SequenceStep(sequence_id=sequence.id, position=position, task_id=task.id))
        label = f"{position}: {task.name}"
        session.add(
            SimilarityRow(matrix_id=matrix.id, index=position, label=label, task_id=task.id)
        )
    return sequence, matrix


def _job_spec(
    body: SequenceCreate, sequence: Sequence, matrix: SimilarityMatrix, tasks: list[Task]
) -> dict[str, Any]:
    """The ``sequence`` job's spec (``contract.specs.SequenceSpec``)."""
    return spec_for("sequence", {
        "sequence_id": sequence.id, "knowledge_base_id": sequence.knowledge_base_id,
        "similarity_matrix_id": matrix.id, "method": body.method, "budget": body.budget,
        "seeds": body.seeds, **_options(body), "tasks": [task_record(task) for task in tasks],
    })  # fmt: skip


class SequenceStore:
    """Sequences and their steps."""

    def __init__(self, ctx: StoreContext) -> None:
        self.ctx = ctx

    def create(
        self, body: SequenceCreate, key: IdempotencyKey | None
    ) -> tuple[SequenceCreated, bool]:
        """Submit a sequence (all or nothing), then send its job.

        Registers inline tasks, and makes the knowledge base if asked, the steps, the matrix
        and the sequence job.
        """
        fingerprint = request_hash(body.model_dump(mode="json"))
        with self.ctx.writing() as session:
            replayed = find_replay(session, key, "sequence", fingerprint)
            if replayed is not None:
                return self._created(session, self._get(session, replayed)), True
            tasks, probes = self._resolve_tasks(
                session, body, self.ctx.settings.allowed_env_modules()
            )
            kb = _knowledge_base_for(session, body)
            sequence, matrix = _sequence_rows(session, body, kb, tasks)
            job = new_job(
                session, "sequence", spec=_job_spec(body, sequence, matrix, tasks),
                sequence_id=sequence.id,
            )  # fmt: skip
            session.flush()
            remember(session, key, "sequence", fingerprint, sequence.id)
            created = self._created(session, sequence)
        dispatch_new_jobs(self.ctx, [*probes, job])
        return created, False

    def get(self, sequence_id: int) -> SequenceOut:
        """A sequence with its steps."""
        with self.ctx.reading() as session:
            return sequence_out(session, self._get(session, sequence_id))

    def page(
        self, limit: int, cursor: str | None, status: str | None, name: str | None = None
    ) -> Page[SequenceSummary]:
        """Sequences in creation order, with their step totals.

        Args:
            limit: The most sequences on the page.
            cursor: ``next_cursor`` of the previous page (with the same filters).
            status: Only sequences of this status.
            name: Only sequences whose name holds this text, ignoring case (``%`` and ``_``
                are plain characters here, not wildcards).
        """
        statement = select(Sequence)
        if status is not None:
            statement = statement.where(Sequence.status == status)
        if name:
            statement = statement.where(Sequence.name.icontains(name, autoescape=True))
        with self.ctx.reading() as session:
            rows, next_cursor = paginate(session, statement, Sequence.id, limit, cursor)
            return Page(items=sequence_summaries(session, rows), next_cursor=next_cursor)

    def cancel(self, sequence_id: int) -> SequenceOut:
        """Stop the running step's jobs.

        The sequence and its unfinished steps become ``cancelled``; finished steps and their
        entries stay.
        """
        now = utcnow()
        with self.ctx.writing() as session:
            sequence = self._get(session, sequence_id)
            if sequence.status in ("succeeded", "failed"):
                raise Conflict(f"sequence {sequence_id} already {sequence.status}")
            revoke: list[int] = []
            job = _sequence_job(session, sequence_id)
            if job is not None:
                revoke = cancel_jobs(session, job, now)
            finish_sequence(session, sequence_id, "cancelled", None, now)
            out = sequence_out(session, sequence)
        for job_id in revoke:
            self.ctx.dispatcher.revoke(job_id)
        return out

    def delete(self, sequence_id: int) -> None:
        """Delete a finished sequence with its steps, jobs, runs and matrix (entries stay)."""
        with self.ctx.writing() as session:
            sequence = self._get(session, sequence_id)
            if sequence.status not in TERMINAL_STATUSES:
                raise Conflict(f"sequence {sequence_id} is {sequence.status}; cancel it first")
            session.delete(sequence)

    def update_step(self, sequence_id: int, position: int, body: StepUpdate) -> StepOut:
        """A worker's news about one step (fields it omits stay as they are)."""
        now = utcnow()
        with self.ctx.writing() as session:
            sequence = self._get(session, sequence_id)
            if sequence.status != "running":
                raise Conflict(f"sequence {sequence_id} is {sequence.status}, not running")
            step = session.scalar(
                select(SequenceStep).where(
                    SequenceStep.sequence_id == sequence_id, SequenceStep.position == position
                )
            )
            if step is None:
                raise NotFound(f"step of sequence {sequence_id}", position)
            changes = body.provided()
            for field in ("source_entry_id", "entry_id"):
                if changes.get(field) is not None:
                    self._check_entry(session, sequence.knowledge_base_id, field, changes[field])
            if changes.get("job_id") is not None and session.get(Job, changes["job_id"]) is None:
                raise InvalidInput("job_id", f"job {changes['job_id']} does not exist")
            self._write_similarity(session, sequence_id, position, changes)
            self._apply(step, changes, now)
            row = sequence_rows(session, sequence_id, position).get(position, RowScores())
            task = session.get(Task, step.task_id)
            return step_out(step, row, task.name if task else "")

    def figures(self, sequence_id: int) -> dict[str, ArtifactOut]:
        """The newest figure artifact of each name its jobs uploaded."""
        with self.ctx.reading() as session:
            self._get(session, sequence_id)
            job_ids = select(Job.id).where(Job.sequence_id == sequence_id)
            artifacts = session.scalars(
                select(Artifact)
                .where(Artifact.job_id.in_(job_ids), Artifact.kind == "figure")
                .order_by(Artifact.id)
            )
            newest: dict[str, ArtifactOut] = {}
            for artifact in artifacts:
                name = artifact.meta.get("figure")
                if isinstance(name, str) and artifact.uri is not None:
                    newest[name] = ArtifactOut.model_validate(artifact)
                    newest[name].stored = True
            return newest

    # ---- helpers -----------------------------------------------------------------------

    @staticmethod
    def _write_similarity(
        session: Session, sequence_id: int, position: int, changes: dict[str, Any]
    ) -> None:
        """Move ``similarity`` (and its details) out of ``changes`` into the step's matrix row.

        The row's cells are the only place a step's similarity is stored.
        """
        similarity = changes.pop("similarity", None)
        details = changes.pop("similarity_details", None)
        if details is not None and similarity is None:
            raise InvalidInput("similarity_details", "send it with the similarity it describes")
        if similarity is None:
            return
        matrix_id = _matrix_id(session, sequence_id)
        assert matrix_id is not None
        write_row(
            session, matrix_id, position, similarity, "similarity", details, "similarity_details"
        )

    @staticmethod
    def _apply(step: SequenceStep, changes: dict[str, Any], now: Any) -> None:
        for field, value in changes.items():
            setattr(step, field, value)
        if changes.get("status") == "running" and step.started_at is None:
            step.started_at = now
        if changes.get("status") in TERMINAL_STATUSES:
            step.finished_at = now

    @staticmethod
    def _check_entry(session: Session, knowledge_base_id: int, field: str, entry_id: int) -> None:
        entry = session.get(KnowledgeBaseEntry, entry_id)
        if entry is None or entry.knowledge_base_id != knowledge_base_id:
            raise InvalidInput(
                field, f"entry {entry_id} is not in knowledge base {knowledge_base_id}"
            )

    @staticmethod
    def _resolve_tasks(
        session: Session, body: SequenceCreate, env_modules: frozenset[str]
    ) -> tuple[list[Task], list[Job]]:
        tasks: list[Task] = []
        probes: list[Job] = []
        for index, item in enumerate(body.tasks):
            if isinstance(item, int):
                task = session.get(Task, item)
                if task is None:
                    raise InvalidInput(f"tasks[{index}]", f"task {item} does not exist")
                if task.status == "invalid":
                    raise InvalidInput(f"tasks[{index}]", f"task {item} is invalid: {task.error}")
            else:
                try:
                    task, probe = add_task(session, item, env_modules)
                except InvalidInput as exc:
                    raise InvalidInput(f"tasks[{index}].{exc.field}", exc.message) from exc
                probes.append(probe)
            tasks.append(task)
        return tasks, probes

    @staticmethod
    def _created(session: Session, sequence: Sequence) -> SequenceCreated:
        job = _sequence_job(session, sequence.id)
        matrix_id = _matrix_id(session, sequence.id)
        assert job is not None and matrix_id is not None
        return SequenceCreated(
            id=sequence.id,
            status=sequence.status,
            knowledge_base_id=sequence.knowledge_base_id,
            job_id=job.id,
            similarity_matrix_id=matrix_id,
        )

    @staticmethod
    def _get(session: Session, sequence_id: int) -> Sequence:
        sequence = session.get(Sequence, sequence_id)
        if sequence is None:
            raise NotFound("sequence", sequence_id)
        return sequence
