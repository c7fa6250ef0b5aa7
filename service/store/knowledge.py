"""Knowledge bases and their entries."""

from __future__ import annotations

import math
from collections.abc import Sequence as Seq
from typing import Any

from sqlalchemy import exists, select
from sqlalchemy.orm import Session

from contract.common import Page
from contract.worker import (
    EntryCreate,
)
from service.db.models import (
    Artifact,
    Job,
    KnowledgeBase,
    KnowledgeBaseEntry,
    Sequence,
    SequenceStep,
    Task,
)
from service.errors import Conflict, InvalidInput, NotFound
from service.schemas.knowledge import (
    EntryForgetting,
    EntryOut,
    EntryStep,
    EntryTransfer,
    KnowledgeBaseCreate,
    KnowledgeBaseOut,
    LineageEdge,
    LineageNode,
    LineageOut,
)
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


def _usage(session: Session, kb_ids: list[int]) -> dict[int, dict[str, int]]:
    """Per knowledge base: entries, stored transitions, artifact bytes, worker RAM bytes.

    Two statements whatever the number of knowledge bases: the entries' sizes and artifact
    ids, then the sizes of those artifacts.
    """
    usage = {
        kb_id: {"n_entries": 0, "n_stored_transitions": 0, "disk_bytes": 0, "memory_bytes": 0}
        for kb_id in kb_ids
    }
    rows = session.execute(
        select(
            KnowledgeBaseEntry.knowledge_base_id,
            KnowledgeBaseEntry.kind,
            KnowledgeBaseEntry.n_transitions,
            KnowledgeBaseEntry.policy_artifact_id,
            KnowledgeBaseEntry.dataset_artifact_id,
            KnowledgeBaseEntry.meta,
        ).where(KnowledgeBaseEntry.knowledge_base_id.in_(kb_ids))
    ).all()
    artifacts: dict[int, int] = {}
    for kb_id, kind, n_transitions, policy_id, dataset_id, meta in rows:
        totals, storage = usage[kb_id], (meta or {}).get("storage") or {}
        totals["n_entries"] += 1
        if kind == "continuous":
            totals["n_stored_transitions"] += int(storage.get("n_stored", n_transitions))
        totals["memory_bytes"] += int(storage.get("memory_bytes") or 0)
        for artifact_id in (policy_id, dataset_id, (meta or {}).get("bundle_artifact_id")):
            if isinstance(artifact_id, int):
                artifacts[artifact_id] = kb_id
    sizes = session.execute(
        select(Artifact.id, Artifact.size_bytes).where(Artifact.id.in_(list(artifacts)))
    )
    for artifact_id, size in sizes:
        usage[artifacts[artifact_id]]["disk_bytes"] += int(size or 0)
    return usage


def _kb_out(
    session: Session, kb: KnowledgeBase, usage: dict[str, int] | None = None
) -> KnowledgeBaseOut:
    out = KnowledgeBaseOut.model_validate(kb)
    for key, value in (usage if usage is not None else _usage(session, [kb.id])[kb.id]).items():
        setattr(out, key, value)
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


_ENTRY_COLUMNS = (
    "id", "knowledge_base_id", "task_id", "kind", "n_transitions", "final_return",
    "policy_artifact_id", "dataset_artifact_id", "job_id", "meta", "created_at",
)  # fmt: skip
"""The attributes of an entry row that :class:`EntryOut` shows as they are."""


def _task_names(session: Session, task_ids: set[int]) -> dict[int, str]:
    """The names of tasks by id."""
    rows = session.execute(select(Task.id, Task.name).where(Task.id.in_(task_ids)))
    return {task_id: name for task_id, name in rows}


def _made_by(session: Session, entry_ids: list[int]) -> dict[int, EntryStep]:
    """The step that consolidated each entry (the first in (sequence, position) order)."""
    rows = session.execute(
        select(SequenceStep.entry_id, SequenceStep.sequence_id, SequenceStep.position)
        .where(SequenceStep.entry_id.in_(entry_ids))
        .order_by(SequenceStep.sequence_id, SequenceStep.position)
    )
    made: dict[int, EntryStep] = {}
    for entry_id, sequence_id, position in rows:
        if entry_id is not None:
            made.setdefault(entry_id, EntryStep(sequence_id=sequence_id, position=position))
    return made


def _transfers(session: Session, entry_ids: list[int]) -> dict[int, list[EntryTransfer]]:
    """The steps that transferred from each entry, in (sequence, position) order."""
    rows = session.execute(
        select(
            SequenceStep.source_entry_id, SequenceStep.sequence_id, SequenceStep.position,
            SequenceStep.task_id, Task.name, SequenceStep.entry_id,
        )
        .join(Task, Task.id == SequenceStep.task_id)
        .where(SequenceStep.source_entry_id.in_(entry_ids))
        .order_by(SequenceStep.sequence_id, SequenceStep.position)
    )  # fmt: skip
    into: dict[int, list[EntryTransfer]] = {}
    for source, sequence_id, position, task_id, task_name, entry_id in rows:
        if source is None:
            continue
        into.setdefault(source, []).append(
            EntryTransfer(
                sequence_id=sequence_id,
                position=position,
                task_id=task_id,
                task_name=task_name,
                entry_id=entry_id,
            )
        )
    return into


def _number(value: Any) -> float | None:
    """A finite JSON number as a float; anything else (``null``, text, ``true``) is ``None``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:  # an integer beyond any float
        return None
    return number if math.isfinite(number) else None


def _record_entry_id(record: Any) -> int | None:
    """The entry a forgetting record is about: an integer, or digits (workers' string ids)."""
    if not isinstance(record, dict):
        return None
    entry_id = record.get("entry_id")
    if isinstance(entry_id, str) and entry_id.isascii() and entry_id.isdigit():
        return int(entry_id)
    if isinstance(entry_id, int) and not isinstance(entry_id, bool):
        return entry_id
    return None


def _forgetting(
    session: Session, knowledge_base_id: int, entry_ids: list[int]
) -> dict[int, list[EntryForgetting]]:
    """Each entry's forgetting records, from the finished steps of the base's sequences.

    Steps come in the order they finished; a step's records in the order it listed them.
    ``metrics`` is free-form JSON, so records that are not objects about an entry are skipped.
    """
    wanted = set(entry_ids)
    rows = session.execute(
        select(SequenceStep.sequence_id, SequenceStep.position, SequenceStep.metrics["forgetting"])
        .join(Sequence, Sequence.id == SequenceStep.sequence_id)
        .where(
            Sequence.knowledge_base_id == knowledge_base_id, SequenceStep.finished_at.is_not(None)
        )
        .order_by(SequenceStep.finished_at, SequenceStep.id)
    )
    found: dict[int, list[EntryForgetting]] = {}
    for sequence_id, position, records in rows:
        for record in records if isinstance(records, list) else []:
            entry_id = _record_entry_id(record)
            if entry_id not in wanted:
                continue
            found.setdefault(entry_id, []).append(
                EntryForgetting(
                    sequence_id=sequence_id,
                    position=position,
                    stored_return=_number(record.get("stored_return")),
                    current_return=_number(record.get("current_return")),
                    change=_number(record.get("change")),
                )
            )
    return found


def entries_out(
    session: Session, knowledge_base_id: int, entries: Seq[KnowledgeBaseEntry]
) -> list[EntryOut]:
    """The bodies of entries of one knowledge base, in a fixed number of queries.

    Their task names, the steps that made them, the steps that transferred from them and
    their forgetting records are each read for all of ``entries`` at once.
    """
    if not entries:
        return []
    ids = [entry.id for entry in entries]
    names = _task_names(session, {entry.task_id for entry in entries})
    made = _made_by(session, ids)
    into = _transfers(session, ids)
    forgetting = _forgetting(session, knowledge_base_id, ids)
    return [
        EntryOut.model_validate(
            {
                **{column: getattr(entry, column) for column in _ENTRY_COLUMNS},
                "task_name": names.get(entry.task_id, ""),
                "made_by": made.get(entry.id),
                "transferred_into": into.get(entry.id, []),
                "forgetting": forgetting.get(entry.id, []),
            }
        )
        for entry in entries
    ]


def lineage(session: Session, knowledge_base_id: int) -> LineageOut:
    """The transfer graph of a knowledge base (two queries after the base's own)."""
    get_knowledge_base(session, knowledge_base_id)
    nodes = session.execute(
        select(
            KnowledgeBaseEntry.id, Task.name, KnowledgeBaseEntry.final_return,
            KnowledgeBaseEntry.n_transitions,
        )
        .join(Task, Task.id == KnowledgeBaseEntry.task_id)
        .where(KnowledgeBaseEntry.knowledge_base_id == knowledge_base_id)
        .order_by(KnowledgeBaseEntry.id)
    )  # fmt: skip
    edges = session.execute(
        select(
            SequenceStep.source_entry_id, SequenceStep.sequence_id, SequenceStep.position,
            SequenceStep.entry_id,
        )
        .join(KnowledgeBaseEntry, KnowledgeBaseEntry.id == SequenceStep.source_entry_id)
        .where(KnowledgeBaseEntry.knowledge_base_id == knowledge_base_id)
        .order_by(SequenceStep.sequence_id, SequenceStep.position)
    )  # fmt: skip
    return LineageOut(
        knowledge_base_id=knowledge_base_id,
        nodes=[
            LineageNode(
                entry_id=entry_id,
                task_name=name,
                final_return=final_return,
                n_transitions=n_transitions,
            )
            for entry_id, name, final_return, n_transitions in nodes
        ],
        edges=[
            LineageEdge(
                source_entry_id=source,
                sequence_id=sequence_id,
                position=position,
                entry_id=entry_id,
            )
            for source, sequence_id, position, entry_id in edges
            if source is not None
        ],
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
            usage = _usage(session, [kb.id for kb in rows])
            items = [_kb_out(session, kb, usage[kb.id]) for kb in rows]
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
            items = entries_out(session, knowledge_base_id, rows)
            return Page(items=items, next_cursor=next_cursor)

    def entry(self, knowledge_base_id: int, entry_id: int) -> EntryOut:
        """One entry."""
        with self.ctx.reading() as session:
            entry = self._entry(session, knowledge_base_id, entry_id)
            return entries_out(session, knowledge_base_id, [entry])[0]

    def lineage(self, knowledge_base_id: int) -> LineageOut:
        """The transfer graph of a knowledge base: its entries and the steps between them."""
        with self.ctx.reading() as session:
            return lineage(session, knowledge_base_id)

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
                first = session.get(KnowledgeBaseEntry, replayed)
                if first is None:
                    raise NotFound(f"entry of knowledge base {knowledge_base_id}", replayed)
                return entries_out(session, first.knowledge_base_id, [first])[0], True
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
            return entries_out(session, knowledge_base_id, [entry])[0], False

    @staticmethod
    def _entry(session: Session, knowledge_base_id: int, entry_id: int) -> KnowledgeBaseEntry:
        entry = session.get(KnowledgeBaseEntry, entry_id)
        if entry is None or entry.knowledge_base_id != knowledge_base_id:
            raise NotFound(f"entry of knowledge base {knowledge_base_id}", entry_id)
        return entry
