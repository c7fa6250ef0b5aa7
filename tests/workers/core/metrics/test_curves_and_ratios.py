"""Transfer metrics against numbers computed by hand."""

from __future__ import annotations

import math

import pytest

from workers.core.metrics import (
    asymptotic_return,
    compare_to_scratch,
    jumpstart,
    sequence_score,
    time_to_threshold,
    total_reward,
    total_reward_ratio,
)

STEPS = [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]
RISING = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]


def test_jumpstart_and_asymptote() -> None:
    assert jumpstart([3.0, 1.0]) == 3.0
    assert asymptotic_return(RISING) == 9.0  # the last 10% of 10 points is 1 point
    assert asymptotic_return(list(range(20))) == 18.5  # the last 2 of 20
    assert asymptotic_return([1.0, 2.0, 4.0]) == 4.0  # ceil(0.3) = 1
    with pytest.raises(ValueError):
        asymptotic_return([])


def test_total_reward_is_the_trapezoid_area() -> None:
    # y = x / 10 on [0, 90]: the area is 90 * 9 / 2
    assert total_reward(STEPS, RISING) == pytest.approx(405.0)
    assert total_reward([0, 10], [-2.0, -2.0]) == -20.0
    assert total_reward([5], [3.0]) == 0.0
    with pytest.raises(ValueError, match="increase"):
        total_reward([0, 0], [1.0, 1.0])


def test_time_to_threshold() -> None:
    assert time_to_threshold(STEPS, RISING, 4.5) == 50.0
    assert time_to_threshold(STEPS, RISING, 100.0) is None
    assert time_to_threshold(STEPS, RISING, None) is None


def test_eq_6_1_divides_by_the_size_of_the_scratch_area() -> None:
    assert total_reward_ratio(150.0, 100.0, scale=1e3) == 0.5
    assert total_reward_ratio(50.0, 100.0, scale=1e3) == -0.5
    # a negative scratch area: more reward (-50 > -100) is a positive ratio
    assert total_reward_ratio(-50.0, -100.0, scale=1e3) == 0.5
    assert total_reward_ratio(-150.0, -100.0, scale=1e3) == -0.5
    # near zero relative to the curves' scale: undefined
    assert total_reward_ratio(5.0, 0.5, scale=1e4) is None
    assert total_reward_ratio(5.0, 0.5, scale=10.0) == 9.0


def test_compare_to_scratch_reports_both_areas() -> None:
    transfer = [5.0] * 10  # area 450
    report = compare_to_scratch(STEPS, transfer, STEPS, RISING, threshold=4.5)
    assert (report.total_reward, report.scratch_total_reward) == (450.0, pytest.approx(405.0))
    assert report.total_reward_ratio == pytest.approx(45.0 / 405.0)
    assert report.transfer_ratio == pytest.approx(450.0 / 405.0)
    assert (report.jumpstart, report.scratch_jumpstart) == (5.0, 0.0)
    assert (report.time_to_threshold, report.scratch_time_to_threshold) == (0.0, 50.0)
    assert report.to_dict()["scratch_asymptotic_return"] == 9.0


def test_a_flat_zero_scratch_curve_has_no_ratio() -> None:
    report = compare_to_scratch(STEPS, RISING, STEPS, [0.0] * 10)
    assert report.total_reward_ratio is None and report.transfer_ratio is None
    assert report.scratch_total_reward == 0.0


def test_the_sequence_score_sums_the_defined_ratios() -> None:
    total, undefined = sequence_score([0.5, None, 1.25, -0.25])
    assert math.isclose(total, 1.5) and undefined == 1
