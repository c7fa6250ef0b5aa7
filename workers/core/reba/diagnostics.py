"""Whether an alignment carries information, measured on the target's own points.

A collapsed alignment maps every target point to (nearly) one source point: Eq. 5.12 then
scores the reward models' distributions, not the alignment, and Algorithm 2's transferred
policy acts with one constant action. Three numbers tell it from a working one:

* ``reconstruction_ratio``: MSE of ``g⁻¹(g(y))`` over the target's variance (1: the decoder
  outputs the mean, nothing is kept; 0: perfect);
* ``mapped_spread``: mean std of ``f⁻¹(g(y))`` over the mean std of ``y`` itself, both in
  normalised units (0: every target point maps to the same source point; 1: the map keeps
  the target's spread, as the identity of a twin does exactly);
* ``code_cosine``: mean cosine between the codes ``g(y)`` of distinct target points (1: all
  codes parallel, so a direction-reading decoder outputs one point).

``collapsed`` is set when any of them crosses :data:`COLLAPSE_THRESHOLDS`; the values there
sit between what a collapsed and a working alignment measured on real data
(``docs/simknot-core.md``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

COLLAPSE_THRESHOLDS = {"reconstruction_ratio": 0.9, "mapped_spread": 0.2, "code_cosine": 0.98}
"""An alignment is collapsed when reconstruction_ratio > 0.9, mapped_spread < 0.2 or
code_cosine > 0.98."""

MAX_COSINE_POINTS = 1000
"""``code_cosine`` uses at most this many target points (evenly strided): 10⁶ pairs."""


class TargetAlignment(Protocol):
    """What the diagnostics read of an alignment (``SpaceAlignment`` has it)."""

    def encode_y(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """``g(y)``."""
        ...

    def decode_y(self, z: NDArray[np.floating]) -> NDArray[np.float32]:
        """``g⁻¹(z)``."""
        ...

    def y_to_x(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """``f⁻¹(g(y))``."""
        ...


@dataclass(frozen=True)
class MappingDiagnostics:
    """The three measurements of one space's alignment (see the module docstring)."""

    reconstruction_ratio: float
    mapped_spread: float
    code_cosine: float

    @property
    def collapsed(self) -> bool:
        """Whether any measurement crosses its :data:`COLLAPSE_THRESHOLDS` value."""
        limits = COLLAPSE_THRESHOLDS
        return (
            self.reconstruction_ratio > limits["reconstruction_ratio"]
            or self.mapped_spread < limits["mapped_spread"]
            or self.code_cosine > limits["code_cosine"]
        )

    def to_dict(self) -> dict[str, float | bool]:
        """JSON form, ``collapsed`` included."""
        return {**asdict(self), "collapsed": self.collapsed}


def mean_pairwise_cosine(codes: NDArray[np.floating]) -> float:
    """Mean cosine between distinct rows of ``codes`` (``(n, m)``, n ≥ 2)."""
    norms = np.linalg.norm(codes, axis=1, keepdims=True)
    unit = np.asarray(codes, np.float64) / np.maximum(norms, 1e-12)
    n = len(unit)
    total = unit.sum(axis=0)
    # Σ_{i≠j} u_i·u_j = ‖Σ u_i‖² - Σ ‖u_i‖², without the n × n matrix.
    off_diagonal = float(total @ total) - float(np.square(unit).sum())
    return off_diagonal / (n * n - n)


def mapping_diagnostics(
    alignment: TargetAlignment, target: NDArray[np.float32]
) -> MappingDiagnostics:
    """Diagnose ``alignment`` (X = source, Y = target) on the target's normalised points.

    The spread is relative to the target's own, not the source's: a source collected by
    another policy spreads differently (a trained IDP source is 1.6-1.8× tighter
    than a 2,000-step IDP target, so the identity itself would score 1.7 against it).
    """
    variance = float(target.var(axis=0).mean()) or 1.0
    spread = float(target.std(axis=0).mean()) or 1.0
    reconstructed = alignment.decode_y(alignment.encode_y(target))
    mapped = alignment.y_to_x(target)
    stride = max(1, -(-len(target) // MAX_COSINE_POINTS))
    sample = target[::stride]
    cosine = mean_pairwise_cosine(alignment.encode_y(sample)) if len(sample) > 1 else 1.0
    return MappingDiagnostics(
        reconstruction_ratio=float(np.square(reconstructed - target).mean()) / variance,
        mapped_spread=float(mapped.std(axis=0).mean()) / spread,
        code_cosine=cosine,
    )


def collapse_warning(diagnostics: dict[str, Any]) -> str | None:
    """A one-line warning for a pair's diagnostics (``alignment_diagnostics``'s form), or None."""
    collapsed = [
        f"{space} (reconstruction_ratio {d['reconstruction_ratio']:.2f}, mapped_spread "
        f"{d['mapped_spread']:.2f}, code_cosine {d['code_cosine']:.3f})"
        for space in ("states", "actions")
        if (d := diagnostics.get(space)) and d.get("collapsed")
    ]
    if not collapsed:
        return None
    return (
        f"the alignment of {' and '.join(collapsed)} collapsed: target points map to nearly one "
        "source point, so the similarity reflects the reward models, not the alignment"
    )
