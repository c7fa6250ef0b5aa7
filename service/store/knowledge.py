"""Knowledge bases and their entries."""

from __future__ import annotations

from sqlalchemy import exists, func, select
from sqlalchemy.orm import Session

from contract.common import Page
from contract.worker import (
    EntryCreate,
)
from service.db.models import Artifact, Job, KnowledgeBase, KnowledgeBaseEntry, Sequence, Task
from service.errors import Conflict, InvalidInput, NotFound
from service.schemas.knowledge import EntryOut, KnowledgeBaseCreate, KnowledgeBaseOut
from service.store.context import StoreContext
from service.store.idempotency import IdempotencyKey, find_replay, remember, request_hash
from service.store.pagination import paginate
from service.store.similarity import touch_matrices_scoring


def get_knowledge_base(session: Session, knowledge_base_id: int) -> KnowledgeBase:
    """A knowledge base, or 404."""
    kb = session.get(KnowledgeBase, knowledge_base_id)
    if kb is None:
        raise NotFound("knowledge base", knowledge_base_id)
    return kb


def _entry_counts(session: Session, kb_ids: list[int]) -> dict[int, int]:
    rows = session.execute(
        select(KnowledgeBaseEntry.knowledge_base_id, func.count())
        .where(KnowledgeBaseEntry.knowledge_base_id.in_(kb_ids))
        .group_by(KnowledgeBaseEntry.knowledge_base_id)
    )
    return {kb_id: count for kb_id, count in rows}


def _kb_out(session: Session, kb: KnowledgeBase, n_entries: int | None = None) -> KnowledgeBaseOut:
    out = KnowledgeBaseOut.model_validate(kb)
    out.n_entries = (
        n_entries if n_entries is not None else _entry_counts(session, [kb.id]).get(kb.id, 0)
    )
    return out


def _in_use_by_active_sequence(session: Session, knowledge_base_id: int) -> bool:
    return bool(
        session.scalar(
            select(
                exists().where(
                    Sequence.knowledge_base_id == knowledge_base_id,
                    Sequence.status.in_(("queued", "running")),
                )
            )
        )
    )


class KnowledgeStore:
    """Knowledge bases (users) and their entries (written by workers)."""

    def __init__(self, ctx: StoreContext) -> None:
        self.ctx = ctx

    def create(
        self, body: KnowledgeBaseCreate, key: IdempotencyKey | None
    ) -> tuple[KnowledgeBaseOut, bool]:
        """A new, empty knowledge base."""
        fingerprint = request_hash(body.model_dump(mode="json"))
        with self.ctx.writing() as session:
            replayed = find_replay(session, key, "knowledge_base", fingerprint)
            if replayed is not None:
                return _kb_out(session, get_knowledge_base(session, replayed)), True
            kb = KnowledgeBase(name=body.name, description=body.description)
            session.add(kb)
            session.flush()
            remember(session, key, "knowledge_base", fingerprint, kb.id)
            return _kb_out(session, kb), False

    def get(self, knowledge_base_id: int) -> KnowledgeBaseOut:
        """One knowledge base."""
        with self.ctx.reading() as session:
            return _kb_out(session, get_knowledge_base(session, knowledge_base_id))

    def page(self, limit: int, cursor: str | None) -> Page[KnowledgeBaseOut]:
        """Knowledge bases in creation order."""
        with self.ctx.reading() as session:
            rows, next_cursor = paginate(
                session, select(KnowledgeBase), KnowledgeBase.id, limit, cursor
            )
            counts = _entry_counts(session, [kb.id for kb in rows])
            items = [_kb_out(session, kb, counts.get(kb.id, 0)) for kb in rows]
            return Page(items=items, next_cursor=next_cursor)

    def delete(self, knowledge_base_id: int) -> None:
        """Delete a knowledge base (and its entries) that no sequence refers to."""
        with self.ctx.writing() as session:
            kb = get_knowledge_base(session, knowledge_base_id)
            if session.scalar(
                select(exists().where(Sequence.knowledge_base_id == knowledge_base_id))
            ):
                raise Conflict(
                    f"knowledge base {knowledge_base_id} belongs to sequences; delete them first"
                )
            entry_ids = list(
                session.scalars(
                    select(KnowledgeBaseEntry.id).where(
                        KnowledgeBaseEntry.knowledge_base_id == knowledge_base_id
                    )
                )
            )
            touch_matrices_scoring(session, entry_ids)
            session.delete(kb)

    def entries(self, knowledge_base_id: int, limit: int, cursor: str | None) -> Page[EntryOut]:
        """A knowledge base's entries in the order they were consolidated."""
        with self.ctx.reading() as session:
            get_knowledge_base(session, knowledge_base_id)
            statement = select(KnowledgeBaseEntry).where(
                KnowledgeBaseEntry.knowledge_base_id == knowledge_base_id
            )
            rows, next_cursor = paginate(session, statement, KnowledgeBaseEntry.id, limit, cursor)
            return Page(items=[EntryOut.model_validate(e) for e in rows], next_cursor=next_cursor)

    def entry(self, knowledge_base_id: int, entry_id: int) -> EntryOut:
        """One entry."""
        with self.ctx.reading() as session:
            return EntryOut.model_validate(self._entry(session, knowledge_base_id, entry_id))

    def delete_entry(self, knowledge_base_id: int, entry_id: int) -> None:
        """Delete an entry while no sequence is learning against its knowledge base."""
        with self.ctx.writing() as session:
            entry = self._entry(session, knowledge_base_id, entry_id)
            if _in_use_by_active_sequence(session, knowledge_base_id):
                raise Conflict(
                    f"a running sequence uses knowledge base {knowledge_base_id}; "
                    "cancel it or wait for it to end"
                )
            touch_matrices_scoring(session, [entry.id])
            session.delete(entry)

    def add_entry(
        self, knowledge_base_id: int, body: EntryCreate, key: IdempotencyKey
    ) -> tuple[EntryOut, bool]:
        """Consolidate a learned task (worker); a replayed key returns the first entry."""
        fingerprint = request_hash({"kb": knowledge_base_id, **body.model_dump(mode="json")})
        with self.ctx.writing() as session:
            replayed = find_replay(session, key, "entry", fingerprint)
            if replayed is not None:
                return EntryOut.model_validate(session.get(KnowledgeBaseEntry, replayed)), True
            get_knowledge_base(session, knowledge_base_id)
            if session.get(Task, body.task_id) is None:
                raise InvalidInput("task_id", f"task {body.task_id} does not exist")
            for field in ("policy_artifact_id", "dataset_artifact_id"):
                artifact_id = getattr(body, field)
                if artifact_id is not None and session.get(Artifact, artifact_id) is None:
                    raise InvalidInput(field, f"artifact {artifact_id} does not exist")
            if body.job_id is not None:
                job = session.get(Job, body.job_id)
                if job is None:
                    raise InvalidInput("job_id", f"job {body.job_id} does not exist")
                if job.status != "running":
                    raise Conflict(f"job {job.id} is {job.status}; it cannot add entries")
            entry = KnowledgeBaseEntry(
                knowledge_base_id=knowledge_base_id,
                task_id=body.task_id,
                kind=body.kind,
                n_transitions=body.n_transitions,
                final_return=body.final_return,
                policy_artifact_id=body.policy_artifact_id,
                dataset_artifact_id=body.dataset_artifact_id,
                job_id=body.job_id,
                meta=body.metadata,
            )
            session.add(entry)
            session.flush()
            remember(session, key, "entry", fingerprint, entry.id)
            return EntryOut.model_validate(entry), False

    @staticmethod
    def _entry(session: Session, knowledge_base_id: int, entry_id: int) -> KnowledgeBaseEntry:
        entry = session.get(KnowledgeBaseEntry, entry_id)
        if entry is None or entry.knowledge_base_id != knowledge_base_id:
            raise NotFound(f"entry of knowledge base {knowledge_base_id}", entry_id)
        return entry
