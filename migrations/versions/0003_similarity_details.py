"""Similarity details: references, margin and diagnostics beside every score.

``similarity_cells.details`` and ``sequence_steps.similarity_details`` (JSON, null for rows
written before).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-16 08:00:00.000000
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from service.db.base import JSONType

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply this revision."""
    op.add_column("similarity_cells", sa.Column("details", JSONType, nullable=True))
    op.add_column("sequence_steps", sa.Column("similarity_details", JSONType, nullable=True))


def downgrade() -> None:
    """Revert this revision (plain ``DROP COLUMN``, as in 0002)."""
    op.drop_column("sequence_steps", "similarity_details")
    op.drop_column("similarity_cells", "details")
