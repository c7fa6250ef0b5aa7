"""``train_models``: several regressors on one input, early stopping, persistence, seeding."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from workers.core.models import ModelConfig, Regressors, train_models
from workers.core.seeding import Stream, numpy_generator

CONFIG = ModelConfig(hidden_sizes=(32, 32), lr=3e-3, batch_size=64, epochs=30, patience=None)


def _task(n: int, seed: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    x = np.random.default_rng(seed).random((n, 2)).astype(np.float32)
    reward = np.sin(3.0 * x[:, 0]) + x[:, 1] ** 2
    transition = np.stack([x[:, 0] * x[:, 1], np.cos(2.0 * x[:, 1])], axis=1)
    return x, {"reward": reward, "transition": transition}


@pytest.fixture(scope="module")
def fitted() -> tuple[Regressors, object]:
    x, targets = _task(1000, 0)
    return train_models(x, targets, CONFIG, seed=0)


def test_learns_a_known_function_far_better_than_the_mean(fitted) -> None:
    models, _ = fitted
    x, targets = _task(500, 1)  # fresh points
    assert models.outputs == {"reward": 1, "transition": 2} and models.in_dim == 2
    reward = models.predict("reward", x)
    assert reward.shape == (500, 1) and reward.dtype == np.float32
    assert ((reward[:, 0] - targets["reward"]) ** 2).mean() < 0.05 * targets["reward"].var()
    transition = models.predict("transition", torch.from_numpy(x))
    assert transition.shape == (500, 2)
    mse = ((transition - targets["transition"]) ** 2).mean(axis=0)
    assert (mse < 0.05 * targets["transition"].var(axis=0)).all()
    np.testing.assert_array_equal(
        models.predict_tensor("reward", torch.from_numpy(x)).numpy(), reward
    )


def test_without_patience_every_epoch_runs_on_every_row(fitted) -> None:
    _, history = fitted
    assert len(history.train) == CONFIG.epochs and history.holdout == []
    assert history.best_epoch == CONFIG.epochs - 1
    assert set(history.train[0]) == {"reward", "transition"}
    assert history.train[-1]["reward"] < 0.1 * history.train[0]["reward"]


def test_early_stopping_on_noise_keeps_the_best_epoch() -> None:
    rng = np.random.default_rng(2)
    x, noise = rng.random((1000, 2)).astype(np.float32), rng.random(1000).astype(np.float32)
    config = dataclasses.replace(CONFIG, epochs=200, patience=3)
    models, history = train_models(x, {"reward": noise}, config, seed=0)
    ran = len(history.train)
    assert ran < config.epochs and len(history.holdout) == ran
    held = [h["reward"] for h in history.holdout]
    assert history.best_epoch == int(np.argmin(held)) == ran - 1 - config.patience
    # The kept parameters are the best epoch's: recompute its held-out loss (the seeded split).
    holdout = numpy_generator(0, Stream.EVALUATION).permutation(1000)[:100]
    kept = ((models.predict("reward", x[holdout])[:, 0] - noise[holdout]) ** 2).mean()
    assert kept == pytest.approx(held[history.best_epoch], rel=1e-5)


def test_save_and_load_round_trip(fitted, tmp_path: Path) -> None:
    models, _ = fitted
    models.save(tmp_path / "kb", "models")
    loaded = Regressors.load(tmp_path / "kb", "models")
    assert loaded.config == CONFIG and loaded.outputs == models.outputs
    x, _ = _task(50, 3)
    for name in ("reward", "transition"):
        np.testing.assert_array_equal(loaded.predict(name, x), models.predict(name, x))


def test_same_seed_same_predictions() -> None:
    x, targets = _task(300, 4)
    config = dataclasses.replace(CONFIG, epochs=3)
    a, history_a = train_models(x, targets, config, seed=7)
    b, history_b = train_models(x, targets, config, seed=7)
    c, _ = train_models(x, targets, config, seed=8)
    assert history_a.train == history_b.train
    np.testing.assert_array_equal(a.predict("transition", x), b.predict("transition", x))
    assert not np.array_equal(a.predict("transition", x), c.predict("transition", x))


def test_should_stop_ends_training_after_the_epoch() -> None:
    x, targets = _task(200, 5)
    _, history = train_models(x, targets, CONFIG, should_stop=lambda: True)
    assert len(history.train) == 1 and history.best_epoch == 0
