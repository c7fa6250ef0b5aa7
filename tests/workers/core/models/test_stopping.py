"""Stopping model fitting inside an epoch, and what a stop means for a source's models."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests.workers.core.stop_requests import stop_after, yes_on_call
from workers.core import stopping
from workers.core.models import ModelConfig, train_models
from workers.core.stopping import StoppedError

CONFIG = ModelConfig(hidden_sizes=(32, 32), batch_size=64, epochs=50, patience=None)


def _task(n: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    x = np.random.default_rng(0).random((n, 4)).astype(np.float32)
    return x, {"reward": x.sum(axis=1), "transition": x[:, :2] * 2.0}


def test_fitting_stops_mid_epoch_after_k_questions(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stopping, "POLL_SECONDS", 0.0)  # asked before every batch
    x, targets = _task(2000)  # 32 batches per epoch
    should_stop, calls = yes_on_call(4)
    _, history = train_models(x, targets, CONFIG, should_stop=should_stop)
    assert history.train == []  # three batches in: no epoch finished
    assert calls[0] == 4 and history.stopped


def test_fitting_returns_soon_after_the_stop_request() -> None:
    x, targets = _task(200_000)  # an epoch: ~3,000 batches, seconds
    event, when = stop_after(0.3)
    _, history = train_models(x, targets, CONFIG, should_stop=event.is_set)
    latency = time.monotonic() - when[0]
    assert latency < stopping.POLL_SECONDS + 0.5, latency
    assert history.stopped and history.train == []


def test_source_models_are_never_half_fitted() -> None:
    from tests.workers.core.similarity.synthetic import synthetic_task
    from workers.core.knowledge.base import train_source_models
    from workers.core.knowledge.prepared import prepare

    data = prepare(synthetic_task(), index=False)
    with pytest.raises(StoppedError):
        train_source_models(data, CONFIG, 0, should_stop=lambda: True)
