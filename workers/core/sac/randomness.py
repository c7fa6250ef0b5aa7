"""Per-seed random streams for the gradient updates, drawn in pools.

Each seed owns a ``torch.Generator``; every ``pool`` updates it draws that many updates'
replay indices and Gaussian noise in two calls, instead of 2 small calls per update. A seed's
draws come from its own generator only, so they do not depend on which seeds run beside it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch
from torch import Tensor

from workers.core.seeding import Stream, torch_generator

_INDEX_RANGE = 2**62  # raw draws are reduced modulo the buffer size (bias < 1e-12)


class UpdateDraws(NamedTuple):
    """The randomness of one update for S seeds."""

    indices: Tensor
    """Replay rows, ``(S, B)`` int64, in ``[0, size)``."""
    noise: Tensor
    """ε for the policy at s and at s', ``(S, 2, B, A)``."""
    half_noise_sq: Tensor
    """``0.5 ε²`` (the Gaussian log-density's data term), ``(S, 2, B, A)``."""


class UpdateRandomness:
    """Pools of replay indices and policy noise, refilled per seed from its own generator."""

    def __init__(self, seeds: Sequence[int], batch_size: int, act_dim: int, pool: int) -> None:
        self.generators = [torch_generator(seed, Stream.UPDATE_NOISE) for seed in seeds]
        self.batch_size, self.act_dim, self.pool = batch_size, act_dim, pool
        n = len(self.generators)
        self._raw_indices = torch.empty(n, pool, batch_size, dtype=torch.int64)
        self._noise = torch.empty(n, pool, 2, batch_size, act_dim)
        self._half_noise_sq = torch.empty_like(self._noise)
        self.position = pool  # empty: the first draw fills the pools

    def _refill(self) -> None:
        for i, generator in enumerate(self.generators):
            torch.randint(
                _INDEX_RANGE,
                self._raw_indices.shape[1:],
                generator=generator,
                out=self._raw_indices[i],
            )
            torch.randn(self._noise.shape[1:], generator=generator, out=self._noise[i])
        torch.mul(self._noise.square(), 0.5, out=self._half_noise_sq)
        self.position = 0

    def draw(self, buffer_size: int) -> UpdateDraws:
        """The next update's draws, with indices in ``[0, buffer_size)``."""
        if self.position == self.pool:
            self._refill()
        k = self.position
        self.position += 1
        return UpdateDraws(
            torch.remainder(self._raw_indices[:, k], buffer_size),
            self._noise[:, k],
            self._half_noise_sq[:, k],
        )

    def state_dict(self) -> dict[str, object]:
        """Generator states, pools and position (what a checkpoint saves)."""
        return {
            "generators": [g.get_state() for g in self.generators],
            "raw_indices": self._raw_indices.clone(),
            "noise": self._noise.clone(),
            "position": self.position,
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Restore what :meth:`state_dict` saved."""
        states = state["generators"]
        assert isinstance(states, list) and len(states) == len(self.generators)
        for generator, s in zip(self.generators, states, strict=True):
            generator.set_state(s)
        raw, noise = state["raw_indices"], state["noise"]
        assert isinstance(raw, Tensor) and isinstance(noise, Tensor)
        self._raw_indices.copy_(raw)
        self._noise.copy_(noise)
        torch.mul(self._noise.square(), 0.5, out=self._half_noise_sq)
        position = state["position"]
        assert isinstance(position, int)
        self.position = position
