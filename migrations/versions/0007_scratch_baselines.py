"""Scratch baselines: trained SAC-from-scratch curves, kept for reuse across sequences.

A new table only. On SQLite it is created with ``AUTOINCREMENT`` (as 0004 gave every id
table).

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-16 23:30:00.000000
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from service.db.base import JSONType, UTCDateTime

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply this revision."""
    op.create_table(
        "scratch_baselines",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("key", sa.String(length=64), nullable=False),
        sa.Column("env_id", sa.String(length=200), nullable=False),
        sa.Column("seeds", JSONType, nullable=False),
        sa.Column("inputs", JSONType, nullable=False),
        sa.Column("steps", JSONType, nullable=False),
        sa.Column("curves", JSONType, nullable=False),
        sa.Column("origin", JSONType, nullable=False),
        sa.Column("created_at", UTCDateTime(), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_scratch_baselines")),
        sa.UniqueConstraint("key", name=op.f("uq_scratch_baselines_key")),
        sqlite_autoincrement=True,
    )
    with op.batch_alter_table("scratch_baselines", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_scratch_baselines_env_id"), ["env_id"], unique=False)


def downgrade() -> None:
    """Revert this revision (the stored baselines are lost; steps keep their own copies)."""
    with op.batch_alter_table("scratch_baselines", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_scratch_baselines_env_id"))
    op.drop_table("scratch_baselines")
