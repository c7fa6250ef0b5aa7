"""Deterministic downsampling of learning curves: Largest-Triangle-Three-Buckets.

LTTB (Steinarsson, 2013) keeps the first and last points and, from each of ``n - 2`` equal
buckets in between, the point that spans the largest triangle with the point kept before it
and the mean of the next bucket, so peaks and drops survive. Ties go to the earliest point;
the same input always gives the same output.
"""

from __future__ import annotations

from collections.abc import Sequence


def lttb(steps: Sequence[float], values: Sequence[float], n_out: int) -> list[int]:
    """Indices of the ``n_out`` points to keep (all of them if there are no more).

    Args:
        steps: x coordinates, increasing.
        values: y coordinates.
        n_out: How many points to keep; at least 2.
    """
    n = len(steps)
    if n_out < 2:
        raise ValueError("keep at least 2 points (the first and the last)")
    if n <= n_out:
        return list(range(n))
    if n_out == 2:
        return [0, n - 1]
    kept = [0]
    bucket = (n - 2) / (n_out - 2)
    a = 0
    for i in range(n_out - 2):
        start = int(i * bucket) + 1
        end = int((i + 1) * bucket) + 1
        next_end = min(int((i + 2) * bucket) + 1, n)
        if i == n_out - 3:
            next_start, next_end = n - 1, n
        else:
            next_start = end
        span = next_end - next_start
        mean_x = sum(steps[next_start:next_end]) / span
        mean_y = sum(values[next_start:next_end]) / span
        ax, ay = steps[a], values[a]
        best, best_area = start, -1.0
        for j in range(start, end):
            area = abs((ax - mean_x) * (values[j] - ay) - (ax - steps[j]) * (mean_y - ay))
            if area > best_area:
                best, best_area = j, area
        kept.append(best)
        a = best
    kept.append(n - 1)
    return kept
