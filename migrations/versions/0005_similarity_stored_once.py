"""A step's similarity is stored once: in the cells of its row of the sequence's matrix.

``sequence_steps.similarity`` and ``sequence_steps.similarity_details`` copied the cells, and
deleting an entry removed its cells (``ON DELETE CASCADE``) but not the copy. The upgrade first
writes a cell for every score a step holds that its row lacks, while the entry still exists
(the scores of deleted entries are the stale copy this revision removes), then drops both
columns. The downgrade adds them back and fills them from the cells.

Both drops are a plain ``ALTER TABLE ... DROP COLUMN`` (SQLite 3.35+, as in 0002); restoring
``NOT NULL`` on SQLite copies ``sequence_steps`` (``migrations/env.py`` turns foreign keys off
around the copy and checks them after).

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16 13:00:00.000000
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

import sqlalchemy as sa
from alembic import op

from service.db.base import JSONType, UTCDateTime

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# The tables as this revision finds them (not the models, which move on).
steps = sa.table(
    "sequence_steps",
    sa.column("sequence_id", sa.Integer),
    sa.column("position", sa.Integer),
    sa.column("task_id", sa.Integer),
    sa.column("similarity", JSONType),
    sa.column("similarity_details", JSONType),
)
sequences = sa.table("sequences", sa.column("id", sa.Integer), sa.column("name", sa.String))
tasks = sa.table("tasks", sa.column("id", sa.Integer), sa.column("name", sa.String))
entries = sa.table("knowledge_base_entries", sa.column("id", sa.Integer))
matrices = sa.table(
    "similarity_matrices",
    sa.column("id", sa.Integer),
    sa.column("name", sa.String),
    sa.column("sequence_id", sa.Integer),
    sa.column("created_at", UTCDateTime()),
    sa.column("updated_at", UTCDateTime()),
)
rows = sa.table(
    "similarity_rows",
    sa.column("id", sa.Integer),
    sa.column("matrix_id", sa.Integer),
    sa.column("index", sa.Integer),
    sa.column("label", sa.String),
    sa.column("task_id", sa.Integer),
)
cells = sa.table(
    "similarity_cells",
    sa.column("row_id", sa.Integer),
    sa.column("entry_id", sa.Integer),
    sa.column("value", sa.Float),
    sa.column("details", JSONType),
)


def _entry_id(key: str) -> int | None:
    """The entry id a step's similarity key names (ASCII digits only), else ``None``."""
    return int(key) if key.isascii() and key.isdigit() and len(key) <= 10 else None


def _scores_of_existing_entries(
    similarity: dict[str, Any] | None, existing: set[int]
) -> dict[int, float]:
    """A step's scores by entry id, without those of entries that are gone."""
    scores: dict[int, float] = {}
    for key, value in (similarity or {}).items():
        entry_id = _entry_id(key)
        if entry_id in existing and isinstance(value, int | float):
            scores[entry_id] = float(value)
    return scores


def _matrix_id(bind: sa.Connection, sequence_id: int, now: datetime) -> int:
    """The sequence's matrix (made, as a submission makes it, if it has none)."""
    found = bind.execute(
        sa.select(matrices.c.id).where(matrices.c.sequence_id == sequence_id)
    ).scalar()
    if found is not None:
        return int(found)
    name = bind.execute(sa.select(sequences.c.name).where(sequences.c.id == sequence_id)).scalar()
    made = bind.execute(
        matrices.insert()
        .values(
            name=f"sequence {sequence_id}: {name}",
            sequence_id=sequence_id,
            created_at=now,
            updated_at=now,
        )
        .returning(matrices.c.id)
    ).scalar_one()
    return int(made)


def _row_id(bind: sa.Connection, step: sa.Row[Any], now: datetime) -> int:
    """The id of the step's row of its sequence's matrix (made if missing)."""
    matrix_id = _matrix_id(bind, step.sequence_id, now)
    found = bind.execute(
        sa.select(rows.c.id).where(rows.c.matrix_id == matrix_id, rows.c.index == step.position)
    ).scalar()
    if found is not None:
        return int(found)
    task_name = bind.execute(sa.select(tasks.c.name).where(tasks.c.id == step.task_id)).scalar()
    made = bind.execute(
        rows.insert()
        .values(
            matrix_id=matrix_id,
            index=step.position,
            label=f"{step.position}: {task_name}",
            task_id=step.task_id,
        )
        .returning(rows.c.id)
    ).scalar_one()
    return int(made)


def _write_missing_cells(
    bind: sa.Connection, step: sa.Row[Any], scores: dict[int, float], now: datetime
) -> None:
    """Cells for the scores the step's row lacks, and details for cells that have none."""
    row_id = _row_id(bind, step, now)
    details = step.similarity_details or {}
    stored = dict(
        bind.execute(
            sa.select(cells.c.entry_id, cells.c.details).where(cells.c.row_id == row_id)
        ).all()
    )
    for entry_id, value in scores.items():
        detail = details.get(str(entry_id))
        if entry_id not in stored:
            bind.execute(
                cells.insert().values(row_id=row_id, entry_id=entry_id, value=value, details=detail)
            )
        elif stored[entry_id] is None and detail is not None:
            bind.execute(
                cells.update()
                .where(cells.c.row_id == row_id, cells.c.entry_id == entry_id)
                .values(details=detail)
            )


def upgrade() -> None:
    """Apply this revision."""
    bind = op.get_bind()
    existing = set(bind.execute(sa.select(entries.c.id)).scalars())
    now = datetime.now(UTC)
    for step in bind.execute(sa.select(steps)).all():
        scores = _scores_of_existing_entries(step.similarity, existing)
        if scores:
            _write_missing_cells(bind, step, scores, now)
    op.drop_column("sequence_steps", "similarity_details")
    op.drop_column("sequence_steps", "similarity")


def _rows_from_cells(bind: sa.Connection) -> dict[tuple[int, int], tuple[dict, dict]]:
    """Every sequence matrix's cells as ``(sequence id, position) → (scores, details)``."""
    statement = (
        sa.select(
            matrices.c.sequence_id, rows.c.index, cells.c.entry_id, cells.c.value, cells.c.details
        )
        .select_from(cells)
        .join(rows, rows.c.id == cells.c.row_id)
        .join(matrices, matrices.c.id == rows.c.matrix_id)
        .where(matrices.c.sequence_id.is_not(None))
    )
    found: dict[tuple[int, int], tuple[dict, dict]] = {}
    for sequence_id, position, entry_id, value, details in bind.execute(statement):
        scores, described = found.setdefault((sequence_id, position), ({}, {}))
        scores[str(entry_id)] = value
        if details is not None:
            described[str(entry_id)] = details
    return found


def downgrade() -> None:
    """Revert this revision: the columns come back, filled from the cells."""
    op.add_column("sequence_steps", sa.Column("similarity", JSONType, nullable=True))
    op.add_column("sequence_steps", sa.Column("similarity_details", JSONType, nullable=True))
    bind = op.get_bind()
    for (sequence_id, position), (scores, details) in _rows_from_cells(bind).items():
        bind.execute(
            steps.update()
            .where(steps.c.sequence_id == sequence_id, steps.c.position == position)
            .values(similarity=scores, similarity_details=details)
        )
    bind.execute(
        steps.update()
        .where(steps.c.similarity.is_(None))
        .values(similarity={}, similarity_details={})
    )
    with op.batch_alter_table(
        "sequence_steps", table_kwargs={"sqlite_autoincrement": True}
    ) as batch_op:
        batch_op.alter_column("similarity", existing_type=JSONType, nullable=False)
