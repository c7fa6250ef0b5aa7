"""Similarity matrices: rows of scores against knowledge-base entries.

A sequence's matrix has one row per step, and its cells are the only place a step's similarity
is stored: ``write_row`` writes them from a step update, ``sequence_rows`` reads them back for
the steps.
"""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict
from datetime import datetime
from functools import cache

from sqlalchemy import BindParameter, Connection, Executable, bindparam, select, update
from sqlalchemy.orm import Session

from contract.common import MAX_ID, Page
from contract.similarity import CellDetails
from service.db.base import utcnow
from service.db.models import (
    KnowledgeBaseEntry,
    SimilarityCell,
    SimilarityMatrix,
    SimilarityRow,
    Task,
)
from service.errors import InvalidInput, NotFound
from service.schemas.similarity import (
    MatrixColumnOut,
    MatrixRowOut,
    SimilarityMatrixOut,
    SimilarityMatrixSummary,
)
from service.store.context import StoreContext
from service.store.pagination import paginate


def _entry_id(key: str) -> int | None:
    """The entry id a row's key names, or ``None`` if it names none.

    Only ASCII digits count: ``str.isdigit`` also accepts ``"²"``, which ``int`` refuses.
    """
    if not (key.isascii() and key.isdigit()) or len(key) > 10:
        return None
    entry_id = int(key)
    return entry_id if 1 <= entry_id <= MAX_ID else None


def write_row(
    session: Session,
    matrix_id: int,
    index: int,
    values: dict[str, float],
    field: str,
    details: dict[str, CellDetails] | None,
    details_field: str,
) -> None:
    """Replace the scores of row ``index`` (which must exist) with ``values``.

    ``details`` (keyed like ``values``) are stored beside the scores they describe.

    Raises:
        InvalidInput: on ``<field>.<key>`` for a key that is not an existing entry's id, or
            on ``<details_field>.<key>`` for details of a key ``values`` does not score.
    """
    details = details or {}
    for key in details:
        if key not in values:
            raise InvalidInput(f"{details_field}.{key}", f"no score for it in {field}")
    scores: dict[int, float] = {}
    for key, value in values.items():
        entry_id = _entry_id(key)
        if entry_id is None or session.get(KnowledgeBaseEntry, entry_id) is None:
            raise InvalidInput(f"{field}.{key}", "not the id of a knowledge-base entry")
        scores[entry_id] = value
    stored = {int(k): d.model_dump(mode="json") for k, d in details.items()}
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
            existing[entry_id].details = stored.get(entry_id)
        else:
            cell = SimilarityCell(
                row_id=row.id, entry_id=entry_id, value=value, details=stored.get(entry_id)
            )
            session.add(cell)
    matrix = session.get(SimilarityMatrix, matrix_id)
    assert matrix is not None
    matrix.updated_at = utcnow()


@dataclasses.dataclass(frozen=True)
class RowScores:
    """One row's cells as a sequence step shows them, keyed by entry id (as a string)."""

    scores: dict[str, float] = dataclasses.field(default_factory=dict)
    details: dict[str, CellDetails] = dataclasses.field(default_factory=dict)
    """Only for the cells that have details."""


def sequence_rows(
    session: Session, sequence_id: int, index: int | None = None
) -> dict[int, RowScores]:
    """The scored rows of a sequence's matrix by index (all, or only row ``index``).

    One query (cells ⋈ rows ⋈ matrix) however many steps the sequence has; rows without a
    cell are left out.
    """
    statement = (
        select(
            SimilarityRow.index,
            SimilarityCell.entry_id,
            SimilarityCell.value,
            SimilarityCell.details,
        )
        .join(SimilarityCell, SimilarityCell.row_id == SimilarityRow.id)
        .join(SimilarityMatrix, SimilarityMatrix.id == SimilarityRow.matrix_id)
        .where(SimilarityMatrix.sequence_id == sequence_id)
        .order_by(SimilarityRow.index, SimilarityCell.entry_id)
    )
    if index is not None:
        statement = statement.where(SimilarityRow.index == index)
    rows: dict[int, RowScores] = {}
    for row_index, entry_id, value, details in session.execute(statement):
        row = rows.setdefault(row_index, RowScores())
        row.scores[str(entry_id)] = value
        if details is not None:
            row.details[str(entry_id)] = CellDetails.model_validate(details)
    return rows


def collapse_warning(details: CellDetails) -> str:
    """Why a cell's score should not be trusted (its alignment collapsed)."""
    spaces = [
        name
        for name, space in (
            ("states", details.diagnostics.states if details.diagnostics else None),
            ("actions", details.diagnostics.actions if details.diagnostics else None),
        )
        if space is not None and space.collapsed
    ]
    margin = (
        "" if details.margin is None else f" (margin over the collapse value {details.margin:+.3f})"
    )
    return (
        f"the {' and '.join(spaces) or 'state/action'} alignment collapsed: the score{margin} "
        "reflects the reward models, not the alignment"
    )


@cache
def _matrix_statement() -> Executable:
    """The read of ``matrix_out``, built once (building SQL costs more than running it)."""
    matrix_id: BindParameter[int] = bindparam("matrix_id")
    return (
        select(
            SimilarityMatrix.name,
            SimilarityMatrix.sequence_id,
            SimilarityMatrix.job_id,
            SimilarityMatrix.created_at,
            SimilarityMatrix.updated_at,
            SimilarityRow.index,
            SimilarityRow.label,
            SimilarityRow.task_id,
            SimilarityCell.entry_id,
            SimilarityCell.value,
            SimilarityCell.details,
            Task.name,
        )
        .select_from(SimilarityMatrix)
        .outerjoin(SimilarityRow, SimilarityRow.matrix_id == SimilarityMatrix.id)
        .outerjoin(SimilarityCell, SimilarityCell.row_id == SimilarityRow.id)
        .outerjoin(KnowledgeBaseEntry, KnowledgeBaseEntry.id == SimilarityCell.entry_id)
        .outerjoin(Task, Task.id == KnowledgeBaseEntry.task_id)
        .where(SimilarityMatrix.id == matrix_id)
        .order_by(SimilarityRow.index)
    )


def matrix_out(connection: Connection, matrix_id: int) -> SimilarityMatrixOut:
    """Rows in index order × every entry any row scored, in entry order (404 if none).

    One Core query (matrix ⟕ rows ⟕ cells ⟕ entries ⟕ tasks): this is a hot read.
    """
    result = connection.execute(_matrix_statement(), {"matrix_id": matrix_id}).all()
    if not result:
        raise NotFound("similarity matrix", matrix_id)
    name, sequence_id, job_id, created_at, updated_at = result[0][:5]
    rows: dict[int, MatrixRowOut] = {}
    scores: dict[tuple[int, int], float] = {}
    details: dict[tuple[int, int], CellDetails] = {}
    names: dict[int, str] = {}
    for *_, index, label, task_id, entry_id, value, cell_details, task_name in result:
        if index is None:
            continue  # a matrix without rows yet
        if index not in rows:
            rows[index] = MatrixRowOut(label=label, task_id=task_id)
        if entry_id is not None:
            scores[index, entry_id] = value
            names[entry_id] = task_name or "?"
            if cell_details is not None:
                details[index, entry_id] = CellDetails.model_validate(cell_details)
    entry_ids = sorted(names)
    warnings = [
        f"{rows[i].label} × entry {e}: {collapse_warning(d)}"
        for (i, e), d in sorted(details.items())
        if d.collapsed
    ]
    return SimilarityMatrixOut(
        id=matrix_id,
        name=name,
        sequence_id=sequence_id,
        job_id=job_id,
        rows=list(rows.values()),
        columns=[MatrixColumnOut(label=f"entry {e}: {names[e]}", entry_id=e) for e in entry_ids],
        values=[[scores.get((index, e)) for e in entry_ids] for index in rows],
        details=[[details.get((index, e)) for e in entry_ids] for index in rows],
        warnings=warnings,
        created_at=created_at,
        updated_at=updated_at,
    )


def touch_matrices_scoring(session: Session, entry_ids: list[int]) -> None:
    """Move ``updated_at`` of every matrix with a cell for these entries (before they go)."""
    row_ids = select(SimilarityCell.row_id).where(SimilarityCell.entry_id.in_(entry_ids))
    matrix_ids = select(SimilarityRow.matrix_id).where(SimilarityRow.id.in_(row_ids))
    session.execute(
        update(SimilarityMatrix)
        .where(SimilarityMatrix.id.in_(matrix_ids))
        .values(updated_at=utcnow())
    )


@cache
def _updated_at_statement() -> Executable:
    matrix_id: BindParameter[int] = bindparam("matrix_id")
    return select(SimilarityMatrix.updated_at).where(SimilarityMatrix.id == matrix_id)


class SimilarityStore:
    """Similarity matrices.

    Assembled matrices are cached per process, keyed by the matrix's ``updated_at``, which
    every write that changes a matrix moves (rows, cells, and deleting an entry it scored);
    a read asks the database only for that timestamp when the cached copy is current.
    """

    CACHE_SIZE = 256

    def __init__(self, ctx: StoreContext) -> None:
        self.ctx = ctx
        self._cache: OrderedDict[int, tuple[datetime, SimilarityMatrixOut]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, matrix_id: int) -> SimilarityMatrixOut:
        """One matrix, assembled (or from the cache while it is current)."""
        with self.ctx.connection() as connection:
            updated_at = connection.execute(
                _updated_at_statement(), {"matrix_id": matrix_id}
            ).scalar()
            if updated_at is None:
                raise NotFound("similarity matrix", matrix_id)
            with self._lock:
                cached = self._cache.get(matrix_id)
                if cached is not None and cached[0] == updated_at:
                    self._cache.move_to_end(matrix_id)
                    return cached[1]
            matrix = matrix_out(connection, matrix_id)
        with self._lock:
            self._cache[matrix_id] = (matrix.updated_at, matrix)
            self._cache.move_to_end(matrix_id)
            while len(self._cache) > self.CACHE_SIZE:
                self._cache.popitem(last=False)
        return matrix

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
