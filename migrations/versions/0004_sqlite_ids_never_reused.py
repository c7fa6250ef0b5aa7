"""SQLite: ids are never reused after a delete (``AUTOINCREMENT`` on every id column).

Without ``AUTOINCREMENT`` SQLite gives a new row the largest id + 1, so deleting the newest
task and creating another hands out the same id again, and an ``Idempotency-Key`` replay
would return the new task as if it were the one the key made. SQLite cannot add
``AUTOINCREMENT`` in place, so each table is copied (``migrations/env.py`` turns foreign keys
off around the copy and checks them after). PostgreSQL's sequences never reuse an id: nothing
to do there.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16 10:30:00.000000
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

ID_TABLES = (
    "api_tokens",
    "tasks",
    "knowledge_bases",
    "knowledge_base_entries",
    "jobs",
    "sequences",
    "sequence_steps",
    "runs",
    "metric_series",
    "artifacts",
    "similarity_matrices",
    "similarity_rows",
)
"""The tables whose primary key is one integer ``id``."""


def _recreate(autoincrement: bool) -> None:
    if op.get_bind().dialect.name != "sqlite":
        return
    for table in ID_TABLES:
        with op.batch_alter_table(
            table, recreate="always", table_kwargs={"sqlite_autoincrement": autoincrement}
        ):
            pass


def upgrade() -> None:
    """Apply this revision."""
    _recreate(autoincrement=True)


def downgrade() -> None:
    """Revert this revision (ids may be reused again)."""
    _recreate(autoincrement=False)
