"""``train_alignment`` on a small synthetic source/target pair, and ``SpaceAlignment``'s API."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from workers.core.reba.alignment import (
    LOSS_TERMS,
    AlignmentHistory,
    AlignmentSide,
    SpaceAlignment,
    train_alignment,
)
from workers.core.reba.config import ReBAConfig
from workers.core.reba.neighbours import build_neighbour_index
from workers.core.reba.pairing import pair_by_nearest_reward

# Reconstruction weighted up so that 10 short epochs learn the round trip for any seed.
CONFIG = ReBAConfig(
    epochs=10, hidden_sizes=(32, 32), batch_size=64, lambdas=(1.0, 1.0, 10.0, 0.5, 0.05)
)


def _scaled(r: np.ndarray) -> np.ndarray:
    return ((r - r.min()) / (r.max() - r.min())).astype(np.float32)


class Problem:
    def __init__(self) -> None:
        rng = np.random.default_rng(0)
        self.x = rng.random((600, 3)).astype(np.float32)
        self.y = rng.random((400, 2)).astype(np.float32)
        rx = _scaled(np.sin(2.0 * self.x[:, 0]) + self.x[:, 1] * self.x[:, 2])
        ry = _scaled(np.sin(2.0 * self.y[:, 0]) + self.y[:, 1] ** 2)
        self.source = AlignmentSide(self.x, rx, build_neighbour_index(self.x, 2))
        self.target = AlignmentSide(self.y, ry, build_neighbour_index(self.y, 2))
        self.pairs = pair_by_nearest_reward(rx, ry)

    def train(self, config: ReBAConfig = CONFIG, seed: int = 0, **kwargs):
        return train_alignment(self.source, self.target, self.pairs, config, seed, **kwargs)


@pytest.fixture(scope="module")
def problem() -> Problem:
    return Problem()


@pytest.fixture(scope="module")
def trained(problem: Problem) -> tuple[SpaceAlignment, AlignmentHistory]:
    return problem.train()


def test_history_has_every_term_of_every_epoch(problem: Problem, trained) -> None:
    _, history = trained
    assert len(history.epochs) == len(history.seconds_per_epoch) == CONFIG.epochs
    assert history.n_pairs == len(problem.pairs[0])
    assert history.final() == history.epochs[-1]
    assert AlignmentHistory().final() == {}
    for means in history.epochs:
        assert tuple(means) == LOSS_TERMS
        assert all(math.isfinite(v) for v in means.values())
        weighted = sum(lam * means[t] for lam, t in zip(CONFIG.lambdas, LOSS_TERMS, strict=False))
        assert means["total"] == pytest.approx(weighted, rel=1e-4, abs=1e-5)
        assert -1.0 <= means["alignment"] < 0.0 and means["geometry"] > 0.0


def test_total_and_reconstruction_losses_decrease(trained) -> None:
    _, history = trained
    first, last = history.epochs[0], history.epochs[-1]
    assert last["total"] < first["total"] - 0.1
    assert last["reconstruction"] < 0.5 * first["reconstruction"]


def test_mapping_round_trip(problem: Problem, trained) -> None:
    alignment, _ = trained
    x, y = problem.x, problem.y
    assert alignment.latent == 4  # max(3, 2) + 1
    z_x, z_y = alignment.encode_x(x), alignment.encode_y(y)
    assert z_x.shape == (600, 4) and z_y.shape == (400, 4) and z_x.dtype == np.float32
    for data, decoded in ((x, alignment.decode_x(z_x)), (y, alignment.decode_y(z_y))):
        assert decoded.shape == data.shape
        mean_predictor = ((data - data.mean(axis=0)) ** 2).mean()
        assert ((decoded - data) ** 2).mean() < 0.25 * mean_predictor
    for mapped, shape in ((alignment.y_to_x(y), (400, 3)), (alignment.x_to_y(x), (600, 2))):
        assert mapped.shape == shape and np.isfinite(mapped).all()
        assert ((mapped > -0.5) & (mapped < 1.5)).mean() > 0.95
    np.testing.assert_allclose(alignment.y_to_x(y), alignment.decode_x(z_y), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(alignment.x_to_y(x), alignment.decode_y(z_x), rtol=1e-5, atol=1e-6)


def test_save_and_load_give_identical_outputs(problem: Problem, trained, tmp_path: Path) -> None:
    alignment, _ = trained
    alignment.save(tmp_path / "deep", "states")
    loaded = SpaceAlignment.load(tmp_path / "deep", "states")
    assert (loaded.x_dim, loaded.y_dim, loaded.config) == (3, 2, CONFIG)
    np.testing.assert_array_equal(loaded.y_to_x(problem.y), alignment.y_to_x(problem.y))
    np.testing.assert_array_equal(loaded.x_to_y(problem.x), alignment.x_to_y(problem.x))


def test_seed_determines_the_networks(problem: Problem, trained) -> None:
    short = dataclasses.replace(CONFIG, epochs=2)
    a, history_a = problem.train(short, seed=0)
    b, history_b = problem.train(short, seed=0)
    c, _ = problem.train(short, seed=1)
    assert torch.equal(a.nets.flat, b.nets.flat) and history_a.epochs == history_b.epochs
    assert not torch.equal(a.nets.flat, c.nets.flat)
    assert history_a.epochs == trained[1].epochs[:2]  # the first epochs of a longer run
    assert not torch.equal(a.nets.flat, SpaceAlignment(3, 2, short, seed=0).nets.flat)


def test_no_epochs_leaves_the_initial_networks(problem: Problem) -> None:
    alignment, history = problem.train(dataclasses.replace(CONFIG, epochs=0), seed=3)
    assert history.epochs == [] and history.final() == {}
    assert torch.equal(alignment.nets.flat, SpaceAlignment(3, 2, CONFIG, seed=3).nets.flat)


def test_geometry_over_neighbours_needs_both_neighbour_indices(problem: Problem) -> None:
    over_neighbours = dataclasses.replace(CONFIG, geometry="neighbours", epochs=1)
    for source, target in (
        (problem.source._replace(neighbours=None), problem.target),
        (problem.source, problem.target._replace(neighbours=None)),
    ):
        with pytest.raises(ValueError, match="neighbour"):
            train_alignment(source, target, problem.pairs, over_neighbours)
    # Eq. 5.4 over all pairs of a sub-batch reads no index.
    bare = problem.source._replace(neighbours=None), problem.target._replace(neighbours=None)
    _, history = train_alignment(*bare, problem.pairs, dataclasses.replace(CONFIG, epochs=1))
    assert history.epochs[0]["geometry"] > 0.0
    no_geometry = dataclasses.replace(CONFIG, epochs=1, geometry_loss=False, alignment_loss=False)
    _, history = train_alignment(*bare, problem.pairs, no_geometry)
    assert history.epochs[0]["geometry"] == 0.0 and history.epochs[0]["alignment"] == 0.0
    assert history.epochs[0]["reconstruction"] > 0.0


def test_should_stop_and_on_epoch(problem: Problem) -> None:
    seen: list[tuple[int, dict[str, float]]] = []
    # Yes once an epoch is done (a yes inside an epoch is the mid-epoch case).
    _, history = problem.train(
        on_epoch=lambda epoch, means: seen.append((epoch, means)), should_stop=lambda: bool(seen)
    )
    assert len(history.epochs) == 1 and seen == [(0, history.epochs[0])]
    assert history.stopped
    epochs: list[int] = []
    _, history = problem.train(
        on_epoch=lambda epoch, _: epochs.append(epoch), should_stop=lambda: len(epochs) >= 3
    )
    assert len(history.epochs) == 3 and history.stopped
    _, history = problem.train(dataclasses.replace(CONFIG, epochs=2), should_stop=lambda: False)
    assert len(history.epochs) == 2 and not history.stopped
