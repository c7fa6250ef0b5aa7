"""Similarity matrices: rows of scores against knowledge-base entries."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.db.base import utcnow
from service.db.models import (
    Job,
    KnowledgeBaseEntry,
    SimilarityCell,
    SimilarityMatrix,
    SimilarityRow,
    Task,
)
from service.errors import Conflict, InvalidInput, NotFound
from service.schemas.common import Page
from service.schemas.similarity import (
    MatrixColumnOut,
    MatrixRowOut,
    SimilarityMatrixOut,
    SimilarityMatrixSummary,
)
from service.schemas.worker import SimilarityMatrixCreate, SimilarityRowPut
from service.store.context import StoreContext
from service.store.idempotency import IdempotencyKey, find_replay, remember, request_hash
from service.store.pagination import paginate


def write_row(
    session: Session, matrix_id: int, index: int, values: dict[str, float], field: str
) -> dict[int, float]:
    """Replace the scores of row ``index`` (which must exist) with ``values``.

    Raises:
        InvalidInput: on ``<field>.<key>`` for a key that is not an existing entry's id.
    """
    scores: dict[int, float] = {}
    for key, value in values.items():
        if not key.isdigit() or session.get(KnowledgeBaseEntry, int(key)) is None:
            raise InvalidInput(f"{field}.{key}", "not the id of a knowledge-base entry")
        scores[int(key)] = value
    row = session.scalar(
        select(SimilarityRow).where(
            SimilarityRow.matrix_id == matrix_id, SimilarityRow.index == index
        )
    )
    assert row is not None
    existing = {
        c.entry_id: c
        for c in session.scalars(select(SimilarityCell).where(SimilarityCell.row_id == row.id))
    }
    for entry_id, cell in existing.items():
        if entry_id not in scores:
            session.delete(cell)
    for entry_id, value in scores.items():
        if entry_id in existing:
            existing[entry_id].value = value
        else:
            session.add(SimilarityCell(row_id=row.id, entry_id=entry_id, value=value))
    matrix = session.get(SimilarityMatrix, matrix_id)
    assert matrix is not None
    matrix.updated_at = utcnow()
    return scores


def matrix_out(session: Session, matrix: SimilarityMatrix) -> SimilarityMatrixOut:
    """Rows in index order × every entry any row scored, in entry order."""
    rows = list(
        session.scalars(
            select(SimilarityRow)
            .where(SimilarityRow.matrix_id == matrix.id)
            .order_by(SimilarityRow.index)
        )
    )
    cells = session.execute(
        select(SimilarityCell.row_id, SimilarityCell.entry_id, SimilarityCell.value)
        .join(SimilarityRow, SimilarityRow.id == SimilarityCell.row_id)
        .where(SimilarityRow.matrix_id == matrix.id)
    ).all()
    entry_ids = sorted({entry_id for _, entry_id, _ in cells})
    names = dict(
        session.execute(
            select(KnowledgeBaseEntry.id, Task.name)
            .join(Task, Task.id == KnowledgeBaseEntry.task_id)
            .where(KnowledgeBaseEntry.id.in_(entry_ids))
        ).all()
    )
    column_of = {entry_id: j for j, entry_id in enumerate(entry_ids)}
    row_of = {row.id: i for i, row in enumerate(rows)}
    values: list[list[float | None]] = [[None] * len(entry_ids) for _ in rows]
    for row_id, entry_id, value in cells:
        values[row_of[row_id]][column_of[entry_id]] = value
    return SimilarityMatrixOut(
        id=matrix.id,
        name=matrix.name,
        sequence_id=matrix.sequence_id,
        job_id=matrix.job_id,
        rows=[MatrixRowOut(label=row.label, task_id=row.task_id) for row in rows],
        columns=[
            MatrixColumnOut(label=f"entry {e}: {names.get(e, '?')}", entry_id=e) for e in entry_ids
        ],
        values=values,
        created_at=matrix.created_at,
        updated_at=matrix.updated_at,
    )


class SimilarityStore:
    """Similarity matrices."""

    def __init__(self, ctx: StoreContext) -> None:
        self.ctx = ctx

    def get(self, matrix_id: int) -> SimilarityMatrixOut:
        """One matrix, assembled."""
        with self.ctx.reading() as session:
            return matrix_out(session, self._get(session, matrix_id))

    def page(
        self, limit: int, cursor: str | None, sequence_id: int | None
    ) -> Page[SimilarityMatrixSummary]:
        """Matrices in creation order."""
        statement = select(SimilarityMatrix)
        if sequence_id is not None:
            statement = statement.where(SimilarityMatrix.sequence_id == sequence_id)
        with self.ctx.reading() as session:
            rows, next_cursor = paginate(session, statement, SimilarityMatrix.id, limit, cursor)
            return Page(
                items=[SimilarityMatrixSummary.model_validate(m) for m in rows],
                next_cursor=next_cursor,
            )

    def create(
        self, body: SimilarityMatrixCreate, key: IdempotencyKey
    ) -> tuple[SimilarityMatrixOut, bool]:
        """A matrix outside any sequence (worker)."""
        fingerprint = request_hash(body.model_dump(mode="json"))
        with self.ctx.writing() as session:
            replayed = find_replay(session, key, "similarity_matrix", fingerprint)
            if replayed is not None:
                return matrix_out(session, self._get(session, replayed)), True
            if body.job_id is not None and session.get(Job, body.job_id) is None:
                raise InvalidInput("job_id", f"job {body.job_id} does not exist")
            matrix = SimilarityMatrix(name=body.name, job_id=body.job_id)
            session.add(matrix)
            session.flush()
            remember(session, key, "similarity_matrix", fingerprint, matrix.id)
            return matrix_out(session, matrix), False

    def put_row(self, matrix_id: int, index: int, body: SimilarityRowPut) -> SimilarityMatrixOut:
        """Create or replace row ``index`` of a matrix (its natural key: re-puts are harmless).

        A sequence's rows are written through its steps instead.
        """
        with self.ctx.writing() as session:
            matrix = self._get(session, matrix_id)
            if matrix.sequence_id is not None:
                raise Conflict(
                    f"matrix {matrix_id} belongs to sequence {matrix.sequence_id}; "
                    "post its rows as step similarity"
                )
            if body.task_id is not None and session.get(Task, body.task_id) is None:
                raise InvalidInput("task_id", f"task {body.task_id} does not exist")
            row = session.scalar(
                select(SimilarityRow).where(
                    SimilarityRow.matrix_id == matrix_id, SimilarityRow.index == index
                )
            )
            if row is None:
                row = SimilarityRow(matrix_id=matrix_id, index=index, label=body.label)
                session.add(row)
            row.label, row.task_id = body.label, body.task_id
            session.flush()
            write_row(session, matrix_id, index, body.values, "values")
            return matrix_out(session, matrix)

    @staticmethod
    def _get(session: Session, matrix_id: int) -> SimilarityMatrix:
        matrix = session.get(SimilarityMatrix, matrix_id)
        if matrix is None:
            raise NotFound("similarity matrix", matrix_id)
        return matrix
