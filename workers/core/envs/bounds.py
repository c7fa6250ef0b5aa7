"""Normalisation bounds: every variable mapped to [0, 1] for the alignment (SPEC.md §5).

For each variable the bound is the space's where it is finite, else the data's (minimum and
maximum over the data set); which one was used is recorded per variable, so that a data set
saved to disk says how it is to be normalised. Rewards have no space: their bounds are the
data's. A bound whose magnitude is 1e30 or more (float32's "max" used as infinity) counts as
infinite.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

BoundSource = Literal["space", "data"]

INFINITE_BOUND = 1e30
"""Magnitudes from here on count as unbounded (float32's max is often used as infinity)."""


@dataclass(frozen=True)
class Bounds:
    """Per-variable ``[low, high]`` and where each came from.

    Attributes:
        low: Lower bounds, shape ``(d,)``.
        high: Upper bounds, shape ``(d,)``.
        source: ``"space"`` or ``"data"`` per variable, for the record.
    """

    low: NDArray[np.float64]
    high: NDArray[np.float64]
    source: tuple[BoundSource, ...]

    def normalise(self, x: NDArray[np.floating]) -> NDArray[np.float32]:
        """Map ``x`` (``(..., d)``) to [0, 1] per variable; a constant variable maps to 0."""
        width = self.high - self.low
        safe = np.where(width > 0, width, 1.0)
        return ((np.asarray(x, dtype=np.float64) - self.low) / safe).astype(np.float32)

    def denormalise(self, z: NDArray[np.floating]) -> NDArray[np.float32]:
        """Inverse of :meth:`normalise`."""
        width = self.high - self.low
        return (np.asarray(z, dtype=np.float64) * width + self.low).astype(np.float32)


def _finite(bound: NDArray[np.float64]) -> NDArray[np.bool_]:
    return np.isfinite(bound) & (np.abs(bound) < INFINITE_BOUND)


def bounds_from(
    space_low: NDArray[np.floating] | None,
    space_high: NDArray[np.floating] | None,
    data: NDArray[np.floating],
) -> Bounds:
    """Bounds of ``data`` (``(n, d)``): the space's where finite, else the data's.

    Args:
        space_low: The space's lower bounds, or ``None`` if it has none (rewards).
        space_high: The space's upper bounds, or ``None``.
        data: The values seen, one row per sample.
    """
    data = np.asarray(data, dtype=np.float64)
    data = (
        data.reshape(-1, 1)
        if data.ndim == 1
        else data.reshape(len(data), -1 if len(data) else data.shape[-1])
    )
    d = data.shape[1]
    data_low = data.min(axis=0) if len(data) else np.zeros(d)
    data_high = data.max(axis=0) if len(data) else np.ones(d)
    if space_low is None or space_high is None:
        return Bounds(data_low, data_high, tuple("data" for _ in range(d)))
    s_low = np.asarray(space_low, dtype=np.float64).ravel()
    s_high = np.asarray(space_high, dtype=np.float64).ravel()
    use_space = _finite(s_low) & _finite(s_high)
    low = np.where(use_space, s_low, data_low)
    high = np.where(use_space, s_high, data_high)
    source: tuple[BoundSource, ...] = tuple("space" if u else "data" for u in use_space)
    return Bounds(low, high, source)
