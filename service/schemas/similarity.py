"""Similarity-matrix bodies."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel

from contract.common import Output
from contract.similarity import CellDetails


class MatrixRowOut(BaseModel):
    """A target of the matrix."""

    label: str
    task_id: int | None


class MatrixColumnOut(BaseModel):
    """A knowledge-base entry of the matrix."""

    label: str
    entry_id: int


class SimilarityMatrixOut(BaseModel):
    """Targets × knowledge-base entries.

    ``values[i][j]`` is ``None`` where row i was not compared with column j (in a sequence:
    entries consolidated after step i); ``details[i][j]`` stands beside it.
    """

    id: int
    name: str
    sequence_id: int | None
    job_id: int | None
    rows: list[MatrixRowOut]
    columns: list[MatrixColumnOut]
    values: list[list[float | None]]
    details: list[list[CellDetails | None]]
    """Beside ``values[i][j]``: its references, margin and diagnostics (``None`` where the
    cell has none: discrete tasks, or rows written before they were recorded)."""
    warnings: list[str]
    """One line per cell whose alignment collapsed."""
    created_at: datetime
    updated_at: datetime


class SimilarityMatrixSummary(Output):
    """A matrix in a list."""

    id: int
    name: str
    sequence_id: int | None
    job_id: int | None
    created_at: datetime
    updated_at: datetime
