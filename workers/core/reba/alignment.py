"""Train and use one ReBA alignment between a source space X and a target space Y.

``train_alignment`` minimises the approximated ReBA loss (Eq. 5.14) over the matched pairs of
Eq. 5.10, with the geometry term over precomputed neighbours (Eq. 5.11), reconstruction
(Eq. 5.7), cycle consistency (Eq. 5.8) and the latent norm, Adam + unit-wise AGC. States and
actions are aligned separately (§5.1.1), each with its own :class:`SpaceAlignment`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from workers.core.nn.files import load_network, save_network
from workers.core.nn.flat import FlatMLPSet, adaptive_gradient_clip
from workers.core.nn.optim import FusedAdam
from workers.core.reba.config import ReBAConfig
from workers.core.reba.losses import (
    alignment_loss,
    geometry_loss,
    latent_norm,
    reconstruction_loss,
    reward_weight,
)
from workers.core.reba.neighbours import NeighbourIndex
from workers.core.seeding import Stream, torch_generator

LOSS_TERMS = ("alignment", "geometry", "reconstruction", "cycle", "latent_norm", "total")


class AlignmentSide(NamedTuple):
    """One space's training data: normalised points, normalised rewards, neighbours."""

    points: NDArray[np.float32]
    """``(n, d)`` in [0, 1]."""
    rewards: NDArray[np.float32]
    """``(n,)`` in [0, 1]."""
    neighbours: NeighbourIndex | None
    """k nearest neighbours in the original space (needed by the geometry term)."""


class SpaceAlignment:
    """Encoders ``f: X → Z``, ``g: Y → Z`` and decoders ``f⁻¹``, ``g⁻¹`` (normalised data)."""

    def __init__(self, x_dim: int, y_dim: int, config: ReBAConfig, seed: int = 0) -> None:
        self.x_dim, self.y_dim, self.config = x_dim, y_dim, config
        self.latent = config.latent_for(x_dim, y_dim)
        hidden = list(config.hidden_sizes)
        self.nets = FlatMLPSet(
            {
                "f": [x_dim, *hidden, self.latent],
                "g": [y_dim, *hidden, self.latent],
                "f_inv": [self.latent, *hidden, x_dim],
                "g_inv": [self.latent, *hidden, y_dim],
            },
            torch_generator(seed, Stream.NETWORK_INIT),
        )

    def _apply(self, names: tuple[str, ...], data: NDArray[np.floating]) -> NDArray[np.float32]:
        with torch.no_grad():
            out = torch.as_tensor(np.asarray(data, dtype=np.float32))
            for name in names:
                out = self.nets.forward(name, out)
            result: NDArray[np.float32] = out.numpy()
            return result

    def encode_x(self, x: NDArray[np.floating]) -> NDArray[np.float32]:
        """``f(x)``."""
        return self._apply(("f",), x)

    def encode_y(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """``g(y)``."""
        return self._apply(("g",), y)

    def decode_x(self, z: NDArray[np.floating]) -> NDArray[np.float32]:
        """``f⁻¹(z)``."""
        return self._apply(("f_inv",), z)

    def decode_y(self, z: NDArray[np.floating]) -> NDArray[np.float32]:
        """``g⁻¹(z)``."""
        return self._apply(("g_inv",), z)

    def y_to_x(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """``f⁻¹(g(y))``: target points into the source space."""
        return self._apply(("g", "f_inv"), y)

    def x_to_y(self, x: NDArray[np.floating]) -> NDArray[np.float32]:
        """``g⁻¹(f(x))``: source points into the target space."""
        return self._apply(("f", "g_inv"), x)

    def save(self, directory: str | Path, name: str) -> Path:
        """Write ``<name>.pt`` (parameters) and ``<name>.json`` (dims and config)."""
        meta = {"x_dim": self.x_dim, "y_dim": self.y_dim, "config": self.config.to_dict()}
        return save_network(directory, name, self.nets.state_dict(), meta)

    @classmethod
    def load(cls, directory: str | Path, name: str) -> SpaceAlignment:
        """Rebuild what :meth:`save` wrote."""
        state, meta = load_network(directory, name)
        alignment = cls(meta["x_dim"], meta["y_dim"], ReBAConfig.from_dict(meta["config"]))
        alignment.nets.load_state_dict(state)
        return alignment


@dataclass
class AlignmentHistory:
    """Mean loss terms per epoch and timing."""

    epochs: list[dict[str, float]] = field(default_factory=list)
    seconds_per_epoch: list[float] = field(default_factory=list)
    n_pairs: int = 0

    def final(self) -> dict[str, float]:
        """The last epoch's mean loss terms (empty if no epoch ran)."""
        return self.epochs[-1] if self.epochs else {}


def reba_batch_loss(
    alignment: SpaceAlignment,
    x: Tensor,
    y: Tensor,
    rewards_x: Tensor,
    rewards_y: Tensor,
    x_neighbours: Tensor | None,
    y_neighbours: Tensor | None,
    cos_x: Tensor | None,
    cos_y: Tensor | None,
) -> Tensor:
    """The terms of Eq. 5.14 on one batch of matched pairs, ``(6,)``: see ``LOSS_TERMS``.

    Args:
        alignment: The networks.
        x: The pairs' source points, ``(B, |X|)``.
        y: The pairs' target points, ``(B, |Y|)``.
        rewards_x: Rewards of ``x``, ``(B,)``.
        rewards_y: Rewards of ``y``, ``(B,)``.
        x_neighbours: The k neighbours of each x, ``(B, k, |X|)``; ``None`` without the
            geometry term (then also ``y_neighbours``, ``cos_x``, ``cos_y``).
        y_neighbours: The k neighbours of each y, ``(B, k, |Y|)``.
        cos_x: ``cos_d`` of each x to its neighbours, ``(B, k)``.
        cos_y: ``cos_d`` of each y to its neighbours, ``(B, k)``.
    """
    config, nets, batch = alignment.config, alignment.nets, x.shape[0]
    use_geometry = config.geometry_loss and x_neighbours is not None
    zero = x.new_zeros(())
    if use_geometry:
        assert x_neighbours is not None and y_neighbours is not None
        k = x_neighbours.shape[1]
        z_x_all = nets.forward("f", torch.cat([x, x_neighbours.reshape(-1, x.shape[1])]))
        z_y_all = nets.forward("g", torch.cat([y, y_neighbours.reshape(-1, y.shape[1])]))
        z_x, z_y = z_x_all[:batch], z_y_all[:batch]
        assert cos_x is not None and cos_y is not None
        l_geometry = geometry_loss(z_x, z_x_all[batch:].view(batch, k, -1), cos_x) + geometry_loss(
            z_y, z_y_all[batch:].view(batch, k, -1), cos_y
        )
    else:
        z_x, z_y = nets.forward("f", x), nets.forward("g", y)
        l_geometry = zero
    l_align = (
        alignment_loss(z_x, z_y, reward_weight(rewards_x, rewards_y, config.delta))
        if config.alignment_loss
        else zero
    )
    # Decode each code into both spaces: reconstructions and the first half of each cycle.
    decoded_x = nets.forward("f_inv", torch.cat([z_x, z_y]))
    decoded_y = nets.forward("g_inv", torch.cat([z_y, z_x]))
    x_rec, x_from_y = decoded_x[:batch], decoded_x[batch:]
    y_rec, y_from_x = decoded_y[:batch], decoded_y[batch:]
    l_rec = reconstruction_loss(x, x_rec) + reconstruction_loss(y, y_rec)
    # Cycles (Eq. 5.8): x → Z → Y → Z → X and y → Z → X → Z → Y.
    x_cycle = nets.forward("f_inv", nets.forward("g", y_from_x))
    y_cycle = nets.forward("g_inv", nets.forward("f", x_from_y))
    l_cycle = reconstruction_loss(x, x_cycle) + reconstruction_loss(y, y_cycle)
    l_norm = latent_norm(z_x) + latent_norm(z_y)
    lam = config.lambdas
    total = (
        lam[0] * l_align + lam[1] * l_geometry + lam[2] * l_rec + lam[3] * l_cycle + lam[4] * l_norm
    )
    return torch.stack([l_align, l_geometry, l_rec, l_cycle, l_norm, total])


EpochCallback = Callable[[int, dict[str, float]], None]


def train_alignment(
    source: AlignmentSide,
    target: AlignmentSide,
    pairs: tuple[NDArray[np.int64], NDArray[np.int64]],
    config: ReBAConfig,
    seed: int = 0,
    on_epoch: EpochCallback | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> tuple[SpaceAlignment, AlignmentHistory]:
    """Align X (source) and Y (target) by minimising Eq. 5.14 over ``pairs``.

    Args:
        source: X's points, rewards and neighbours.
        target: Y's points, rewards and neighbours.
        pairs: ``(ix, iy)`` from :func:`~workers.core.reba.pairing.pair_by_nearest_reward`.
        config: Hyperparameters.
        seed: Seeds the networks' init and the batch order.
        on_epoch: Called with (epoch, mean loss terms) after each epoch.
        should_stop: Checked after each epoch; ``True`` ends training early.
    """
    x = torch.from_numpy(np.ascontiguousarray(source.points, dtype=np.float32))
    y = torch.from_numpy(np.ascontiguousarray(target.points, dtype=np.float32))
    rx = torch.from_numpy(np.ascontiguousarray(source.rewards, dtype=np.float32))
    ry = torch.from_numpy(np.ascontiguousarray(target.rewards, dtype=np.float32))
    alignment = SpaceAlignment(x.shape[1], y.shape[1], config, seed)
    use_geometry = config.geometry_loss
    if use_geometry and (source.neighbours is None or target.neighbours is None):
        raise ValueError("the geometry term needs both sides' neighbour indices")
    nx = ny = cx = cy = None
    if use_geometry:
        assert source.neighbours is not None and target.neighbours is not None
        nx = torch.from_numpy(source.neighbours.indices[:, : config.k].copy())
        ny = torch.from_numpy(target.neighbours.indices[:, : config.k].copy())
        cx = torch.from_numpy(source.neighbours.cos_d[:, : config.k].copy())
        cy = torch.from_numpy(target.neighbours.cos_d[:, : config.k].copy())
    pair_x, pair_y = torch.from_numpy(pairs[0]), torch.from_numpy(pairs[1])
    n_pairs = len(pair_x)
    optimizer = FusedAdam([alignment.nets.flat], config.lr)
    generator = torch_generator(seed, Stream.UPDATE_NOISE)
    history = AlignmentHistory(n_pairs=n_pairs)
    n_batches = -(-n_pairs // config.batch_size)
    for epoch in range(config.epochs_for(n_batches)):
        started = time.perf_counter()
        order = torch.randperm(n_pairs, generator=generator)
        sums = torch.zeros(len(LOSS_TERMS))
        n_batches = 0
        for start in range(0, n_pairs, config.batch_size):
            chosen = order[start : start + config.batch_size]
            ix, iy = pair_x[chosen], pair_y[chosen]
            batch_neighbours: tuple[Tensor | None, ...] = (None, None, None, None)
            if use_geometry:
                assert nx is not None and ny is not None and cx is not None and cy is not None
                kx, ky = nx[ix], ny[iy]
                batch_neighbours = (
                    x[kx.reshape(-1)].view(len(ix), -1, x.shape[1]),
                    y[ky.reshape(-1)].view(len(iy), -1, y.shape[1]),
                    cx[ix],
                    cy[iy],
                )
            terms = reba_batch_loss(alignment, x[ix], y[iy], rx[ix], ry[iy], *batch_neighbours)
            grad = alignment.nets.flat_gradient(terms[-1])
            grad = adaptive_gradient_clip(
                alignment.nets.flat,
                grad,
                alignment.nets.unit_ids,
                alignment.nets.n_units,
                config.agc_clipping,
            )
            optimizer.step([grad])
            sums += terms.detach()
            n_batches += 1
        means = dict(zip(LOSS_TERMS, (sums / max(n_batches, 1)).tolist(), strict=True))
        history.epochs.append(means)
        history.seconds_per_epoch.append(time.perf_counter() - started)
        if on_epoch is not None:
            on_epoch(epoch, means)
        if should_stop is not None and should_stop():
            break
    return alignment, history
