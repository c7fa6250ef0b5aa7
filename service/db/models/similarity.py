"""Similarity matrices: targets (rows) × knowledge-base entries (columns)."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import Float, ForeignKey, Integer, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from service.db.base import NEVER_REUSE_IDS, Base, JSONType, UTCDateTime, utcnow


class SimilarityMatrix(Base):
    """A matrix of similarity scores; a sequence's has one row per step."""

    __tablename__ = "similarity_matrices"
    __table_args__ = NEVER_REUSE_IDS

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    sequence_id: Mapped[int | None] = mapped_column(
        ForeignKey("sequences.id", ondelete="CASCADE"), default=None, unique=True
    )
    job_id: Mapped[int | None] = mapped_column(
        ForeignKey("jobs.id", ondelete="SET NULL"), default=None
    )
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class SimilarityRow(Base):
    """One target of a matrix (``index`` orders rows; a sequence uses the step position)."""

    __tablename__ = "similarity_rows"
    __table_args__ = (UniqueConstraint("matrix_id", "index"), NEVER_REUSE_IDS)

    id: Mapped[int] = mapped_column(primary_key=True)
    matrix_id: Mapped[int] = mapped_column(ForeignKey("similarity_matrices.id", ondelete="CASCADE"))
    index: Mapped[int] = mapped_column(Integer)
    label: Mapped[str] = mapped_column(String(200))
    task_id: Mapped[int | None] = mapped_column(
        ForeignKey("tasks.id", ondelete="SET NULL"), default=None
    )


class SimilarityCell(Base):
    """The score of one target against one knowledge-base entry."""

    __tablename__ = "similarity_cells"

    row_id: Mapped[int] = mapped_column(
        ForeignKey("similarity_rows.id", ondelete="CASCADE"), primary_key=True
    )
    entry_id: Mapped[int] = mapped_column(
        ForeignKey("knowledge_base_entries.id", ondelete="CASCADE"), primary_key=True
    )
    value: Mapped[float] = mapped_column(Float)
    details: Mapped[dict[str, Any] | None] = mapped_column(JSONType, default=None, nullable=True)
    """References, margin and diagnostics beside ``value`` (``CellDetails``)."""
