"""Similarity-matrix bodies."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, Field

from service.schemas.common import FiniteFloat, Input, Output

ReferenceName = Literal["collapse", "uniform", "identity"]
Seeds = Annotated[int, Field(ge=1, le=1000, strict=True)]


class SpaceDiagnostics(Input):
    """How much one space's alignment keeps, on the target's points (mean over seeds).

    ``reconstruction_ratio``: MSE of g⁻¹(g(y)) over the target's variance (1: nothing kept);
    ``mapped_spread``: spread of f⁻¹(g(y)) over the target's own (0: one point);
    ``code_cosine``: mean cosine between target codes (1: all parallel); ``collapsed``: any
    seed crossed the workers' thresholds (``docs/simknot-core.md``).
    """

    reconstruction_ratio: FiniteFloat
    mapped_spread: FiniteFloat
    code_cosine: FiniteFloat
    collapsed: bool


class AlignmentDiagnostics(Input):
    """Both spaces' diagnostics."""

    states: SpaceDiagnostics
    actions: SpaceDiagnostics


class CellDetails(Input):
    """What stands beside one score: its references, margin, spread and diagnostics.

    ``reference_scores`` are Eq. 5.12 with the same models and hand-made maps (``collapse``:
    every target point to the source's mean; ``uniform``: random points off the data;
    ``identity``: where the spaces match). ``margin`` is the score minus ``collapse``: a score
    with no margin says nothing about the alignment.
    """

    seeds: Seeds
    score_std: FiniteFloat
    reference_scores: dict[ReferenceName, FiniteFloat]
    margin: FiniteFloat | None
    diagnostics: AlignmentDiagnostics | None
    collapsed: bool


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
