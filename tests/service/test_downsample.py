"""``service.downsample``: each bucket's minimum and maximum, deterministic."""

from __future__ import annotations

import math
import random

import pytest

from service.downsample import buckets, minmax


def _noisy(n: int, seed: int = 0, spacing: int = 10) -> tuple[list[int], list[float]]:
    rng = random.Random(seed)
    steps = [spacing * i for i in range(n)]
    values = [math.sin(i / 25) * 50 + rng.gauss(0, 5) for i in range(n)]
    return steps, values


def _by_bucket(steps: list[int], max_points: int) -> dict[int, list[int]]:
    """Indices of the interior points, by bucket (computed apart from ``minmax``)."""
    plan = buckets(steps[0], steps[-1], max_points)
    groups: dict[int, list[int]] = {}
    for i in range(1, len(steps) - 1):
        groups.setdefault((steps[i] - steps[0] - 1) // plan.width, []).append(i)
    return groups


def test_short_series_are_kept_whole() -> None:
    assert minmax([0, 1, 2], [5.0, 6.0, 7.0], 3) == [0, 1, 2]
    assert minmax([0, 1, 2], [5.0, 6.0, 7.0], 10) == [0, 1, 2]
    assert minmax([], [], 5) == []
    assert minmax([7], [1.0], 2) == [0]


@pytest.mark.parametrize("max_points", [1, 0, -3])
def test_fewer_than_two_points_is_an_error(max_points: int) -> None:
    with pytest.raises(ValueError, match="at least 2"):
        minmax([0, 1, 2], [0.0, 1.0, 2.0], max_points)
    with pytest.raises(ValueError, match="at least 2"):
        buckets(0, 10, max_points)


@pytest.mark.parametrize(
    ("n", "max_points"), [(1000, 100), (5000, 200), (101, 3), (10, 9), (7, 4), (250, 2)]
)
def test_at_most_max_points_with_the_first_and_the_last(n: int, max_points: int) -> None:
    steps, values = _noisy(n)
    kept = minmax(steps, values, max_points)
    assert len(kept) <= max_points
    assert kept[0] == 0
    assert kept[-1] == n - 1
    assert kept == sorted(set(kept))


def test_evenly_spaced_points_fill_max_points() -> None:
    steps, values = _noisy(5000)
    assert len(minmax(steps, values, 200)) == 200  # 99 buckets × (min, max) + first + last


@pytest.mark.parametrize(("n", "max_points", "seed"), [(1000, 50, 1), (777, 33, 2), (5000, 501, 3)])
def test_every_bucket_keeps_its_minimum_and_maximum(n: int, max_points: int, seed: int) -> None:
    steps, values = _noisy(n, seed, spacing=3)
    kept = set(minmax(steps, values, max_points))
    expected = {0, n - 1}
    for members in _by_bucket(steps, max_points).values():
        expected.add(min(members, key=lambda i: (values[i], i)))
        expected.add(min(members, key=lambda i: (-values[i], i)))
    assert kept == expected


def test_the_buckets_cover_the_steps_between_the_first_and_the_last() -> None:
    plan = buckets(100, 1100, 12)
    assert plan.count == 5
    assert plan.width == 200  # 999 steps strictly between, in 5 buckets
    assert (1099 - plan.first - 1) // plan.width == plan.count - 1
    assert buckets(0, 1, 10).width == 1  # nothing between: one step-wide bucket, empty


def test_the_same_input_gives_the_same_output() -> None:
    steps, values = _noisy(3000)
    assert minmax(steps, values, 150) == minmax(list(steps), list(values), 150)


def test_a_spike_and_a_drop_survive() -> None:
    n = 2000
    steps = list(range(n))
    values = [1.0] * n
    values[613] = 100.0
    values[1400] = -80.0
    kept = minmax(steps, values, 20)
    assert 613 in kept
    assert 1400 in kept


def test_ties_go_to_the_earliest_point() -> None:
    n = 102
    steps = list(range(n))
    kept = minmax(steps, [3.0] * n, 12)  # flat: each bucket's min and max are its first point
    width = buckets(0, n - 1, 12).width
    assert kept == [0, *range(1, n - 1, width), n - 1]


def test_uneven_steps_use_the_step_as_x() -> None:
    steps = [0, 1, 2, 3, 1000, 1001, 1002, 1003, 1004, 1005]
    values = [0.0, 9.0, -9.0, 0.0, 5.0, 6.0, 4.0, 5.0, 5.0, 5.0]
    # two buckets of 502 steps: [1, 502] holds steps 1-3, [503, 1004] holds 1000-1004
    assert minmax(steps, values, 6) == [0, 1, 2, 5, 6, 9]
