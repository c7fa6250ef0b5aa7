"""Table 5.1's significant top periods on hand-made curves."""

from __future__ import annotations

import numpy as np
import pytest

from workers.core.metrics import dominance_periods, smooth


def test_smoothing_is_a_centred_uniform_window() -> None:
    values = np.zeros(31)
    values[15] = 15.0
    smoothed = smooth(values, 15)
    assert smoothed[15] == pytest.approx(1.0)  # 15 / 15
    assert smoothed[8] == pytest.approx(1.0) and smoothed[22] == pytest.approx(1.0)
    assert smoothed[7] == 0.0 and smoothed[23] == 0.0  # outside the window
    assert np.array_equal(smooth([1.0, 2.0], 1), [1.0, 2.0])


def _seeds(curve: np.ndarray, noise: float, n: int = 5, seed: int = 0) -> np.ndarray:
    return curve + np.random.default_rng(seed).normal(0.0, noise, size=(n, len(curve)))


def test_a_method_that_leads_clearly_owns_that_period() -> None:
    steps = np.arange(40)
    a = np.where(steps < 20, 10.0, 0.0)  # a leads for the first half
    b = np.where(steps < 20, 0.0, 10.0)  # b for the second
    periods = dominance_periods(steps, {"a": _seeds(a, 0.5), "b": _seeds(b, 0.5, seed=1)}, window=1)
    assert [(p.method, p.start_step, p.end_step) for p in periods] == [
        ("a", 0.0, 19.0),
        ("b", 20.0, 39.0),
    ]
    # Table 5.1's score: the winner's mean over seeds, averaged over its period.
    assert periods[0].mean_return == pytest.approx(_seeds(a, 0.5)[:, :20].mean())
    assert periods[1].mean_return == pytest.approx(_seeds(b, 0.5, seed=1)[:, 20:].mean())


def test_equal_curves_have_no_significant_period() -> None:
    steps = np.arange(30)
    runs = _seeds(np.linspace(0, 10, 30), 3.0)
    assert dominance_periods(steps, {"a": runs, "b": runs.copy()}) == []


def test_a_small_lead_within_the_noise_is_not_significant() -> None:
    steps = np.arange(3)
    a = np.array([[1.0, 1.0, 1.0], [3.0, 3.0, 3.0]])  # mean 2.0, sd 1.41
    b = np.array([[1.5, 1.5, 1.5], [2.0, 2.0, 2.0]])  # mean 1.75: a leads, p ≈ 0.85
    assert dominance_periods(steps, {"a": a, "b": b}, window=1) == []


def test_a_leader_must_beat_every_other_method() -> None:
    steps = np.arange(20)
    top, close, low = np.full(20, 10.0), np.full(20, 9.99), np.full(20, 0.0)
    curves = {"top": _seeds(top, 1.0), "close": _seeds(close, 1.0, seed=3), "low": _seeds(low, 1.0)}
    # top is highest but not significantly better than close: no period anywhere
    assert dominance_periods(steps, curves, window=1) == []
    del curves["close"]
    assert [p.method for p in dominance_periods(steps, curves, window=1)] == ["top"]


def test_inputs_are_checked() -> None:
    with pytest.raises(ValueError, match="two methods"):
        dominance_periods([0, 1], {"a": [[1.0, 2.0], [1.0, 2.0]]})
    with pytest.raises(ValueError, match="2 seeds"):
        dominance_periods([0, 1], {"a": [[1.0, 2.0]], "b": [[1.0, 2.0]]})
