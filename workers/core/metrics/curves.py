"""Single-curve metrics: a learning curve is episodic return (``values``) against env steps."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def _checked(steps: Sequence[float], values: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(steps, dtype=float), np.asarray(values, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or len(x) == 0:
        raise ValueError("a curve needs as many steps as values, and at least one point")
    if np.any(np.diff(x) <= 0):
        raise ValueError("curve steps must increase")
    return x, y


def jumpstart(values: Sequence[float]) -> float:
    """The return at the start of learning (the curve's first point)."""
    if len(values) == 0:
        raise ValueError("an empty curve has no jumpstart")
    return float(values[0])


def asymptotic_return(values: Sequence[float], fraction: float = 0.1) -> float:
    """The mean of the last ``fraction`` of the curve (at least its last point)."""
    if len(values) == 0:
        raise ValueError("an empty curve has no asymptote")
    if not 0 < fraction <= 1:
        raise ValueError("fraction must be in (0, 1]")
    count = max(1, math.ceil(len(values) * fraction))
    return float(np.mean(np.asarray(values, dtype=float)[-count:]))


def total_reward(steps: Sequence[float], values: Sequence[float]) -> float:
    """The area under the curve (trapezoids between evaluation points)."""
    x, y = _checked(steps, values)
    if len(x) == 1:
        return 0.0
    return float(np.trapezoid(y, x))


def time_to_threshold(
    steps: Sequence[float], values: Sequence[float], threshold: float | None
) -> float | None:
    """The first step at which the curve reaches ``threshold`` (``None``: never, or none set)."""
    if threshold is None:
        return None
    x, y = _checked(steps, values)
    reached = np.nonzero(y >= threshold)[0]
    return float(x[reached[0]]) if len(reached) else None
