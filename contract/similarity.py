"""What stands beside a similarity score: references, margin, spread and diagnostics."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from contract.common import FiniteFloat, Input

ReferenceName = Literal[
    "collapse", "uniform", "identity", "identity_env", "dynamics", "hand_written"
]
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
    ``identity`` and ``identity_env``, in normalised and in env units: where the spaces match).
    ``margin`` is the score minus ``collapse``: a score with no margin says nothing about the
    alignment. ``identity_seeds``: how many seeds' scores are an identity map's, which beat the
    learned one (their learned alignments are in ``diagnostics`` but do not set ``collapsed``:
    nothing acts through them). ``dynamics_seeds``: how many seeds' scores are through the
    dynamics-consistent affine maps, whose transitions agreed best with the source's model;
    ``hand_written_seeds``: through the bodies' mappings file's maps (two stock tasks of
    different bodies).
    """

    seeds: Seeds
    score_std: FiniteFloat
    reference_scores: dict[ReferenceName, FiniteFloat]
    margin: FiniteFloat | None
    diagnostics: AlignmentDiagnostics | None
    collapsed: bool
    identity_seeds: Annotated[int, Field(ge=0, le=1000, strict=True)] = 0
    dynamics_seeds: Annotated[int, Field(ge=0, le=1000, strict=True)] = 0
    hand_written_seeds: Annotated[int, Field(ge=0, le=1000, strict=True)] = 0
