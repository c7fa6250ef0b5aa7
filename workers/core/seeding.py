"""Independent random streams derived from one user seed.

A run's seed feeds several generators (network init, update noise, action noise, evaluation
resets). Seeding each with the same integer would make their streams identical; instead each
gets ``SeedSequence([seed, stream, *keys])``, which is independent of the others and of
every other seed, and stable across versions of numpy.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
import torch


class Stream(IntEnum):
    """The named random streams of one seed."""

    NETWORK_INIT = 0
    UPDATE_NOISE = 1
    ACTION_NOISE = 2
    EVALUATION = 3


def derive_seed(seed: int, stream: Stream, *keys: int) -> int:
    """A 63-bit seed for ``stream`` of ``seed`` (further split by ``keys``)."""
    state = np.random.SeedSequence([seed, int(stream), *keys]).generate_state(2, np.uint32)
    return int(state[0]) | (int(state[1] & 0x7FFFFFFF) << 32)


def torch_generator(seed: int, stream: Stream) -> torch.Generator:
    """A CPU ``torch.Generator`` for ``stream`` of ``seed``."""
    generator = torch.Generator()
    generator.manual_seed(derive_seed(seed, stream))
    return generator


def numpy_generator(seed: int, stream: Stream) -> np.random.Generator:
    """A numpy ``Generator`` for ``stream`` of ``seed``."""
    return np.random.default_rng(derive_seed(seed, stream))
