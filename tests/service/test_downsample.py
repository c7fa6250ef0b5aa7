"""``service.downsample.lttb``: Largest-Triangle-Three-Buckets, deterministic."""

from __future__ import annotations

import math
import random

import pytest

from service.downsample import lttb


def _reference(xs: list[float], ys: list[float], threshold: int) -> list[int]:
    """Steinarsson's reference LTTB (his JavaScript, transcribed), as indices."""
    n = len(xs)
    if threshold >= n:
        return list(range(n))
    every = (n - 2) / (threshold - 2)
    a = 0
    sampled = [0]
    for i in range(threshold - 2):
        avg_start = math.floor((i + 1) * every) + 1
        avg_end = min(math.floor((i + 2) * every) + 1, n)
        avg_x = sum(xs[avg_start:avg_end]) / (avg_end - avg_start)
        avg_y = sum(ys[avg_start:avg_end]) / (avg_end - avg_start)
        range_offs = math.floor(i * every) + 1
        range_to = math.floor((i + 1) * every) + 1
        max_area, next_a = -1.0, range_offs
        for j in range(range_offs, range_to):
            area = 0.5 * abs((xs[a] - avg_x) * (ys[j] - ys[a]) - (xs[a] - xs[j]) * (avg_y - ys[a]))
            if area > max_area:
                max_area, next_a = area, j
        sampled.append(next_a)
        a = next_a
    sampled.append(n - 1)
    return sampled


def _noisy(n: int, seed: int = 0) -> tuple[list[float], list[float]]:
    rng = random.Random(seed)
    xs = [float(10 * i) for i in range(n)]
    ys = [math.sin(i / 25) * 50 + rng.gauss(0, 5) for i in range(n)]
    return xs, ys


def test_short_series_are_kept_whole() -> None:
    assert lttb([0, 1, 2], [5.0, 6.0, 7.0], 3) == [0, 1, 2]
    assert lttb([0, 1, 2], [5.0, 6.0, 7.0], 10) == [0, 1, 2]
    assert lttb([], [], 5) == []
    assert lttb([7], [1.0], 2) == [0]


@pytest.mark.parametrize("n_out", [1, 0, -3])
def test_fewer_than_two_points_is_an_error(n_out: int) -> None:
    with pytest.raises(ValueError, match="at least 2"):
        lttb([0, 1, 2], [0.0, 1.0, 2.0], n_out)


@pytest.mark.parametrize(("n", "n_out"), [(1000, 100), (5000, 200), (101, 3), (10, 9), (7, 4)])
def test_n_out_points_with_the_first_and_the_last(n: int, n_out: int) -> None:
    xs, ys = _noisy(n)
    kept = lttb(xs, ys, n_out)
    assert len(kept) == n_out
    assert kept[0] == 0
    assert kept[-1] == n - 1
    assert kept == sorted(set(kept))


def test_two_points_are_the_first_and_the_last() -> None:
    xs, ys = _noisy(50)
    assert lttb(xs, ys, 2) == [0, 49]


@pytest.mark.parametrize(("n", "n_out", "seed"), [(1000, 50, 1), (777, 33, 2), (5000, 500, 3)])
def test_matches_the_reference_algorithm(n: int, n_out: int, seed: int) -> None:
    xs, ys = _noisy(n, seed)
    assert lttb(xs, ys, n_out) == _reference(xs, ys, n_out)


def test_one_point_per_bucket() -> None:
    n, n_out = 1002, 102
    xs, ys = _noisy(n)
    kept = lttb(xs, ys, n_out)
    every = (n - 2) / (n_out - 2)
    for i, index in enumerate(kept[1:-1]):
        assert int(i * every) + 1 <= index < int((i + 1) * every) + 1


def test_the_same_input_gives_the_same_output() -> None:
    xs, ys = _noisy(3000)
    assert lttb(xs, ys, 150) == lttb(list(xs), list(ys), 150)


def test_a_spike_and_a_drop_survive() -> None:
    n = 2000
    xs = [float(i) for i in range(n)]
    ys = [1.0] * n
    ys[613] = 100.0
    ys[1400] = -80.0
    kept = lttb(xs, ys, 20)
    assert 613 in kept
    assert 1400 in kept


def test_ties_go_to_the_earliest_point() -> None:
    n, n_out = 102, 12
    xs = [float(i) for i in range(n)]
    kept = lttb(xs, [3.0] * n, n_out)  # every triangle is flat: all areas tie at 0
    every = (n - 2) / (n_out - 2)
    assert kept == [0, *(int(i * every) + 1 for i in range(n_out - 2)), n - 1]


def test_uneven_steps_are_used_as_x() -> None:
    xs = [0, 1, 2, 3, 1000, 1001, 1002, 1003, 1004, 1005]
    ys = [0.0, 0.0, 0.0, 0.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
    kept = lttb(xs, ys, 4)
    assert kept == _reference([float(x) for x in xs], ys, 4)
