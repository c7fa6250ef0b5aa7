"""Table 5.1: where one method is on top *and* significantly better than every other.

Each seed's curve is smoothed with a centred uniform window of 15 points; at every
evaluation step the top method is the one with the highest mean over its seeds, and the step
counts for it only if a two-sample t-test (Welch's, which does not assume equal variances)
finds it better than each other method at ``alpha`` (two-sided p < ``alpha`` and a higher
mean). Uninterrupted runs of such steps are the periods.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, stats

WINDOW = 15
ALPHA = 0.05


def smooth(
    values: Sequence[float] | NDArray[np.floating], window: int = WINDOW
) -> NDArray[np.float64]:
    """A centred moving average of ``window`` points (edges repeat the end values)."""
    array = np.asarray(values, dtype=float)
    if window <= 1 or array.shape[-1] == 0:
        return array
    return np.asarray(ndimage.uniform_filter1d(array, size=window, axis=-1, mode="nearest"))


@dataclass(frozen=True)
class Period:
    """Steps ``[start_step, end_step]`` (inclusive) where ``method`` is significantly on top."""

    method: str
    start_step: float
    end_step: float
    points: int
    mean_return: float
    """The top method's smoothed mean over its seeds, averaged over the period (the score on
    the left of Table 5.1's slash)."""


def dominance_periods(
    steps: Sequence[float],
    curves: Mapping[str, Sequence[Sequence[float]] | NDArray[np.floating]],
    window: int = WINDOW,
    alpha: float = ALPHA,
) -> list[Period]:
    """The periods of Table 5.1.

    Args:
        steps: The evaluation steps every curve shares.
        curves: Method → its curves, one row per seed (at least 2 seeds for a t-test).
        window: Smoothing window in points.
        alpha: Significance level.
    """
    if len(curves) < 2:
        raise ValueError("dominance needs at least two methods")
    smoothed = {
        m: smooth(np.atleast_2d(np.asarray(c, dtype=float)), window) for m, c in curves.items()
    }
    for method, array in smoothed.items():
        if array.shape[1] != len(steps):
            raise ValueError(f"{method}: {array.shape[1]} points for {len(steps)} steps")
        if array.shape[0] < 2:
            raise ValueError(f"{method}: a t-test needs at least 2 seeds")
    methods = list(smoothed)
    seed_means = {m: array.mean(axis=0) for m, array in smoothed.items()}
    winners: list[str | None] = []
    for t in range(len(steps)):
        means = {m: float(seed_means[m][t]) for m in methods}
        top = max(methods, key=lambda m: means[m])
        better = all(
            means[top] > means[other]
            and stats.ttest_ind(smoothed[top][:, t], smoothed[other][:, t], equal_var=False).pvalue
            < alpha
            for other in methods
            if other != top
        )
        winners.append(top if better else None)
    periods: list[Period] = []
    start = 0
    for t in range(1, len(steps) + 1):
        if t == len(steps) or winners[t] != winners[start]:
            winner = winners[start]
            if winner is not None:
                score = float(seed_means[winner][start:t].mean())
                periods.append(
                    Period(winner, float(steps[start]), float(steps[t - 1]), t - start, score)
                )
            start = t
    return periods
