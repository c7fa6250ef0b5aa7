"""The tanh-squashed diagonal Gaussian policy head (Haarnoja et al. 2018, Appendix C)."""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor

_LOG_2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


class SquashedSample(NamedTuple):
    """A reparameterised action and its log-density."""

    action: Tensor
    """``tanh(u)``, in [-1, 1], shape ``(..., A)``."""
    log_prob: Tensor
    """``log π(a|s)`` with the tanh correction, shape ``(...,)``."""


def squashed_gaussian(
    mean: Tensor, log_std: Tensor, noise: Tensor, half_noise_sq: Tensor | None = None
) -> SquashedSample:
    """Sample ``a = tanh(mean + std·ε)`` and its log-probability.

    The change of variables ``a = tanh(u)`` (Appendix C, Eq. 21) gives
    ``log π(a) = log N(u; mean, std) - Σ log(1 - tanh(u)²)``, and
    ``log(1 - tanh(u)²) = 2 (log 2 - u - softplus(-2u))`` is the numerically stable form.

    Args:
        mean: Gaussian mean, ``(..., A)``.
        log_std: Log standard deviation, already clamped, ``(..., A)``.
        noise: Standard normal ε, ``(..., A)``.
        half_noise_sq: ``0.5 ε²`` if precomputed (it carries no gradient), else computed.
    """
    if half_noise_sq is None:
        half_noise_sq = 0.5 * noise.square()
    u = torch.addcmul(mean, log_std.exp(), noise)
    # log N(u) - log|det da/du| per dimension, constants folded out of the sum.
    per_dim = 2.0 * (u + F.softplus(-2.0 * u)) - log_std - half_noise_sq
    n_dims = mean.shape[-1]
    log_prob = per_dim.sum(-1) - n_dims * (_HALF_LOG_2PI + 2.0 * _LOG_2)
    return SquashedSample(torch.tanh(u), log_prob)
