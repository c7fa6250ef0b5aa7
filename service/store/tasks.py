"""Tasks: registration (checked, then probed by a worker) and reads."""

from __future__ import annotations

from sqlalchemy import exists, func, select
from sqlalchemy.orm import Session

from contract.common import Page
from contract.specs import spec_for
from service.db.models import Job, KnowledgeBaseEntry, SequenceStep, Task
from service.envcheck import check_env_id, check_env_kwargs
from service.errors import Conflict, NotFound
from service.schemas.tasks import TaskCreate, TaskOut, discretize_json
from service.store.context import StoreContext
from service.store.idempotency import IdempotencyKey, find_replay, remember, request_hash
from service.store.jobs import dispatch_new_jobs, new_job
from service.store.pagination import paginate
from service.store.probe import task_record


def _probe_job_ids(session: Session, task_ids: list[int]) -> dict[int, int]:
    """The latest probe job of each task."""
    rows = session.execute(
        select(Job.task_id, func.max(Job.id))
        .where(Job.task_id.in_(task_ids), Job.kind == "probe")
        .group_by(Job.task_id)
    )
    return {task_id: job_id for task_id, job_id in rows if task_id is not None}


def task_out(session: Session, task: Task, probe_job_id: int | None = None) -> TaskOut:
    """The response body of a task (with its latest probe job)."""
    out = TaskOut.model_validate(task)
    out.probe_job_id = probe_job_id or _probe_job_ids(session, [task.id]).get(task.id)
    return out


def add_task(
    session: Session, body: TaskCreate, env_modules: frozenset[str] = frozenset()
) -> tuple[Task, Job]:
    """Check and insert a task and its probe job (in the caller's transaction).

    ``env_modules``: the modules allowed in ``module:Id`` env ids (``Settings.env_modules``).
    """
    spec = check_env_id(body.env_id, env_modules)
    check_env_kwargs(spec, body.env_kwargs)
    task = Task(
        name=body.name,
        env_id=body.env_id,
        env_kwargs=body.env_kwargs,
        reward=body.reward,
        threshold=body.threshold,
        discretize=discretize_json(body.discretize),
        status="probing",
    )
    session.add(task)
    session.flush()
    probe_spec = spec_for("probe", {"task": task_record(task)})
    probe = new_job(session, "probe", spec=probe_spec, task_id=task.id)
    return task, probe


class TaskStore:
    """Tasks."""

    def __init__(self, ctx: StoreContext) -> None:
        self.ctx = ctx

    def create(self, body: TaskCreate, key: IdempotencyKey | None) -> tuple[TaskOut, bool]:
        """Register a task and enqueue its probe; ``True`` with it if this was a replay."""
        fingerprint = request_hash(body.model_dump(mode="json"))
        with self.ctx.writing() as session:
            replayed = find_replay(session, key, "task", fingerprint)
            if replayed is not None:
                return task_out(session, self._get(session, replayed)), True
            task, probe = add_task(session, body, self.ctx.settings.allowed_env_modules())
            remember(session, key, "task", fingerprint, task.id)
            out = task_out(session, task)
        dispatch_new_jobs(self.ctx, [probe])
        return out, False

    def get(self, task_id: int) -> TaskOut:
        """One task."""
        with self.ctx.reading() as session:
            return task_out(session, self._get(session, task_id))

    def page(self, limit: int, cursor: str | None) -> Page[TaskOut]:
        """Tasks in creation order."""
        with self.ctx.reading() as session:
            rows, next_cursor = paginate(session, select(Task), Task.id, limit, cursor)
            probes = _probe_job_ids(session, [t.id for t in rows])
            items = [task_out(session, t, probes.get(t.id)) for t in rows]
            return Page(items=items, next_cursor=next_cursor)

    def delete(self, task_id: int) -> None:
        """Delete a task no knowledge-base entry or sequence uses."""
        with self.ctx.writing() as session:
            task = self._get(session, task_id)
            used = session.scalar(
                select(
                    exists().where(KnowledgeBaseEntry.task_id == task_id)
                    | exists().where(SequenceStep.task_id == task_id)
                )
            )
            if used:
                raise Conflict(
                    f"task {task_id} is used by a knowledge-base entry or a sequence; "
                    "delete those first"
                )
            session.delete(task)

    @staticmethod
    def _get(session: Session, task_id: int) -> Task:
        task = session.get(Task, task_id)
        if task is None:
            raise NotFound("task", task_id)
        return task
