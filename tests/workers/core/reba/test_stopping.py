"""Stopping ReBA alignment training inside an epoch, not only between epochs."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.workers.core.stop_requests import stop_after, yes_on_call
from workers.core import stopping
from workers.core.reba.alignment import AlignmentSide, train_alignment
from workers.core.reba.config import ReBAConfig
from workers.core.reba.neighbours import build_neighbour_index
from workers.core.reba.pairing import pair_by_nearest_reward
from workers.core.stopping import StoppedError

CONFIG = ReBAConfig(epochs=50, hidden_sizes=(32, 32), batch_size=64)


def _sides(n_x: int, n_y: int) -> tuple[AlignmentSide, AlignmentSide, tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(0)
    x = rng.random((n_x, 3)).astype(np.float32)
    y = rng.random((n_y, 2)).astype(np.float32)
    rx, ry = x.mean(axis=1), y.mean(axis=1)
    source = AlignmentSide(x, rx, build_neighbour_index(x, 2))
    target = AlignmentSide(y, ry, build_neighbour_index(y, 2))
    return source, target, pair_by_nearest_reward(rx, ry)


def test_training_stops_mid_epoch_after_k_questions(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stopping, "POLL_SECONDS", 0.0)  # asked before every batch
    source, target, pairs = _sides(600, 400)
    should_stop, calls = yes_on_call(3)
    epochs: list[int] = []
    _, history = train_alignment(
        source, target, pairs, CONFIG, on_epoch=lambda e, _: epochs.append(e),
        should_stop=should_stop,
    )  # fmt: skip
    assert history.epochs == [] and epochs == []  # two batches in: no epoch finished
    assert calls[0] == 3 and history.stopped


def test_training_returns_soon_after_the_stop_request() -> None:
    source, target, pairs = _sides(60_000, 60_000)  # an epoch: ~900 batches, seconds
    event, when = stop_after(0.3)
    _, history = train_alignment(source, target, pairs, CONFIG, should_stop=event.is_set)
    latency = time.monotonic() - when[0]
    assert latency < stopping.POLL_SECONDS + 0.5, latency
    assert history.stopped and history.epochs == []


def test_a_neighbour_index_stops_between_blocks(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stopping, "POLL_SECONDS", 0.0)
    monkeypatch.setattr("workers.core.reba.neighbours.ROWS_PER_QUERY", 100)
    points = np.random.default_rng(0).random((1000, 3))
    should_stop, calls = yes_on_call(4)
    with pytest.raises(StoppedError):
        build_neighbour_index(points, 2, should_stop=should_stop)
    assert calls[0] == 4
    whole = build_neighbour_index(points, 2)  # blocks give the one-query index
    blocked = build_neighbour_index(points, 2, should_stop=lambda: False)
    np.testing.assert_array_equal(whole.indices, blocked.indices)
