"""Tasks: an optional ``discretize`` (``null``, ``"seed"`` or a grid object).

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-20 10:00:00.000000
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from service.db.base import JSONType

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply this revision."""
    op.add_column("tasks", sa.Column("discretize", JSONType, nullable=True))


def downgrade() -> None:
    """Revert this revision.

    A plain ``ALTER TABLE ... DROP COLUMN`` (SQLite 3.35+), not a batch table copy: copying
    ``tasks`` would drop the original under ``PRAGMA foreign_keys=ON`` and so null or refuse
    the jobs, steps and entries that point at it.
    """
    op.drop_column("tasks", "discretize")
