"""Deterministic downsampling of learning curves: the minimum and maximum of each bucket.

The first and last points are always kept. The steps strictly between them are cut into
``(max_points - 2) // 2`` buckets of equal step width, and each non-empty bucket keeps its
lowest and its highest point (ties to the earliest step; one point when they are the same), so
every peak and every drop of the curve survives, the result never has more than
``max_points`` points, and the same series always gives the same points.

``RunStore`` computes this in SQL (one statement, the database does the scan); the Python
version here is the reference it is tested against.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Buckets:
    """The buckets of one downsampling: ``count`` buckets of ``width`` steps each.

    Bucket ``i`` holds the steps ``first + 1 + i * width`` to ``first + (i + 1) * width``
    (and never ``last`` or beyond).
    """

    first: int
    last: int
    count: int
    width: int


def buckets(first: int, last: int, max_points: int) -> Buckets:
    """The buckets between steps ``first`` and ``last`` for at most ``max_points`` points.

    Args:
        first: The series' first step.
        last: The series' last step (above ``first``).
        max_points: How many points to keep in all; at least 2.

    Raises:
        ValueError: ``max_points`` is below 2.
    """
    if max_points < 2:
        raise ValueError("keep at least 2 points (the first and the last)")
    count = (max_points - 2) // 2
    span = max(last - first - 1, 1)  # the steps strictly between the first and the last
    width = -(-span // count) if count else span
    return Buckets(first=first, last=last, count=count, width=width)


def minmax(steps: Sequence[int], values: Sequence[float], max_points: int) -> list[int]:
    """Indices of the points to keep (all of them if there are at most ``max_points``).

    Args:
        steps: Distinct steps, increasing.
        values: The value at each step.
        max_points: How many points to keep at most; at least 2.

    Raises:
        ValueError: ``max_points`` is below 2.
    """
    n = len(steps)
    if max_points < 2:
        raise ValueError("keep at least 2 points (the first and the last)")
    if n <= max_points:
        return list(range(n))
    plan = buckets(steps[0], steps[-1], max_points)
    lowest: dict[int, int] = {}
    highest: dict[int, int] = {}
    for i in range(1, n - 1) if plan.count else ():
        bucket = (steps[i] - plan.first - 1) // plan.width
        if bucket not in lowest or values[i] < values[lowest[bucket]]:
            lowest[bucket] = i
        if bucket not in highest or values[i] > values[highest[bucket]]:
            highest[bucket] = i
    return sorted({0, n - 1, *lowest.values(), *highest.values()})
