"""The terms of the approximated ReBA loss (Eq. 5.14), as pure functions of tensors.

Notation of the seed: X is the source space, Y the target space; ``f: X → Z`` and
``g: Y → Z`` encode, ``f⁻¹: Z → X`` and ``g⁻¹: Z → Y`` decode. Rewards and data are normalised
to [0, 1]. Every term is a batch *mean* (the sums of Eq. 5.10 scaled by a constant, so that the
λ weights of Table A.2 balance terms of comparable size); squared errors are means over the
variables (MSE) and the latent norm is the mean Euclidean norm.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor


def reward_weight(rewards_x: Tensor, rewards_y: Tensor, delta: float) -> Tensor:
    """Eq. 5.3: ``W(r^x, r^y) = exp(-|r^x - r^y| / δ²)``."""
    return torch.exp(-(rewards_x - rewards_y).abs() / (delta * delta))


def alignment_loss(z_x: Tensor, z_y: Tensor, weight: Tensor) -> Tensor:
    """Eq. 5.10 over matched pairs: mean of ``-cos(f(x), g(y)) · W(r^x, r^y)``.

    Args:
        z_x: ``f(x)`` of the pairs' x, ``(B, m)``.
        z_y: ``g(y)`` of the pairs' y, ``(B, m)``.
        weight: ``W(r^x, r^y)`` per pair, ``(B,)``.
    """
    return -(F.cosine_similarity(z_x, z_y, dim=-1) * weight).mean()


def geometry_loss(z: Tensor, z_neighbours: Tensor, target_cos: Tensor) -> Tensor:
    """One side of Eq. 5.11: mean of ``[cos_d(x_i, x_j) - cos(f(x_i), f(x_j))]²``.

    Args:
        z: Latent codes of the points, ``(B, m)``.
        z_neighbours: Latent codes of their k neighbours, ``(B, k, m)``.
        target_cos: ``cos_d`` of each (point, neighbour) in the original space, ``(B, k)``.
    """
    latent_cos = F.cosine_similarity(z.unsqueeze(1), z_neighbours, dim=-1)
    return (target_cos - latent_cos).square().mean()


def all_pairs_geometry_loss(points: Tensor, z: Tensor) -> Tensor:
    """One side of Eq. 5.4 on a sample, over all its ordered pairs i ≠ j.

    The mean of ``[cos_d(x_i, x_j) - cos(f(x_i), f(x_j))]²`` with
    ``cos_d = 1 - 2 ‖x_i - x_j‖ / √N`` (Eq. 5.5-5.6).

    On points drawn uniformly from D_X this is an unbiased estimate of Eq. 5.4's first sum,
    whose normaliser is exactly the number of ordered pairs, ``|D_X|² - |D_X|``.

    Args:
        points: The sample in its original (normalised) space, ``(G, N)``.
        z: Their latent codes, ``(G, m)``.
    """
    n = points.shape[0]
    target_cos = 1.0 - 2.0 * torch.cdist(points, points) / points.shape[1] ** 0.5
    unit = F.normalize(z, dim=-1, eps=1e-8)
    squared = (target_cos - unit @ unit.T).square()
    loss: Tensor = (squared.sum() - squared.diagonal().sum()) / (n * n - n)
    return loss


def reconstruction_loss(original: Tensor, reconstructed: Tensor) -> Tensor:
    """Eq. 5.7 (and Eq. 5.8 for a cycle): mean squared error."""
    return (original - reconstructed).square().mean()


def latent_norm(z: Tensor) -> Tensor:
    """The regulariser of Eq. 5.14: mean ``‖z‖₂``."""
    norms: Tensor = torch.linalg.vector_norm(z, dim=-1)
    return norms.mean()
