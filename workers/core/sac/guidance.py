"""A teacher's pull on the actor: the annealed behaviour-cloning term of a transfer period.

Kickstarting (Schmitt et al. 2018) adds to the student's loss a distillation term toward a
teacher policy whose weight anneals to zero, so the student starts from the teacher's
behaviour and is free of it once its own critic can be trusted. Here the teacher is the
source policy acting through the transfer's maps (Algorithm 2's ``π_src(f⁻¹(g(s)))`` and
``g_A⁻¹(f_A(·))``), deterministic, so the term is the squared distance between the actor's
deterministic action ``tanh(μ(s))`` and the teacher's, in the policy's [-1, 1] units (as
TD3+BC, Fujimoto & Gu 2021). Its weight is relative to the actor's Q term (``λ · mean|Q|``,
TD3+BC's normalisation), so one ``λ`` means the same on tasks whose returns differ by orders
of magnitude.

The teacher's action is computed once per stored state (when the guidance starts for the rows
already in the buffer, then for each new row as it is stored): an update only gathers it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

Teacher = Callable[[NDArray[np.float32]], NDArray[np.float32]]
"""Raw observations ``(S, n, obs_dim)`` → the teacher's actions in [-1, 1], ``(S, n, act_dim)``
(rows of seeds without a teacher are ignored: their weight is 0)."""


class GuidanceBatch(NamedTuple):
    """The teacher's side of one update, for S seeds."""

    targets: Tensor
    """The teacher's actions in [-1, 1] at the batch's states, ``(S, B, A)``."""
    mask: Tensor
    """1.0 where the row has a teacher action, ``(S, B)``."""
    weights: Tensor
    """``λ`` of each seed now (0: no pull), ``(S,)``."""


def behaviour_cloning_term(mean: Tensor, q_pi: Tensor, guidance: GuidanceBatch) -> Tensor:
    """``λ · mean|Q| · mean_b ‖tanh(μ(s)) − a_teacher(s)‖²`` per seed, ``(S,)``.

    Args:
        mean: The actor's Gaussian mean at the batch's states, ``(S, B, A)``.
        q_pi: ``min_j Q_j(s, π(s))`` of the actor loss, ``(S, B)`` (its scale, detached).
        guidance: The teacher's targets, mask and weights.
    """
    squared = (torch.tanh(mean) - guidance.targets).square().mean(dim=-1)
    rows = guidance.mask.sum(dim=-1).clamp(min=1.0)
    distance = (squared * guidance.mask).sum(dim=-1) / rows
    scale = q_pi.detach().abs().mean(dim=-1)
    return guidance.weights * scale * distance


class GuidanceStore:
    """The teacher's action for every replay row of S seeds, and the annealed weights.

    Args:
        n_seeds: Stacked seeds.
        capacity: Replay rows per seed (the buffer's).
        act_dim: Action size.
        teacher: The teacher (see :data:`Teacher`).
        weights: ``λ`` of each seed at the start (0: a seed without a teacher).
        start_step: The env step the guidance starts at.
        anneal_steps: Env steps over which ``λ`` falls linearly to 0 (0: at once).
    """

    def __init__(
        self,
        n_seeds: int,
        capacity: int,
        act_dim: int,
        teacher: Teacher,
        weights: NDArray[np.floating],
        start_step: int,
        anneal_steps: int,
    ) -> None:
        self.teacher = teacher
        self.initial = np.asarray(weights, dtype=np.float32)
        if self.initial.shape != (n_seeds,) or (self.initial < 0).any():
            raise ValueError(f"weights must be {n_seeds} non-negative numbers")
        self.start_step, self.anneal_steps = start_step, anneal_steps
        self.targets = np.zeros((n_seeds, capacity, act_dim), np.float32)
        self.has_target = np.zeros((n_seeds, capacity), np.float32)
        self._flat_targets = torch.from_numpy(self.targets).view(n_seeds * capacity, act_dim)
        self._flat_mask = torch.from_numpy(self.has_target).view(n_seeds * capacity)
        self._row_offsets = (torch.arange(n_seeds) * capacity).unsqueeze(1)
        self._seeds_on = self.initial > 0

    def weights_at(self, step: int) -> NDArray[np.float32]:
        """``λ`` of each seed at env step ``step``."""
        if self.anneal_steps <= 0:
            return np.zeros_like(self.initial)
        left = max(0.0, 1.0 - (step - self.start_step) / self.anneal_steps)
        return (self.initial * left).astype(np.float32)

    def active(self, step: int) -> bool:
        """Whether any seed still feels the pull at ``step``."""
        return bool(self.weights_at(step).any())

    def fill(self, rows: NDArray[np.float32], positions: slice | NDArray[np.int64]) -> None:
        """The teacher's actions for stored states ``rows`` ``(S, n, obs_dim)`` at ``positions``."""
        actions = self.teacher(rows)
        self.targets[:, positions] = actions
        self.has_target[:, positions] = self._seeds_on[:, None]

    def batch(self, indices: Tensor, step: int) -> GuidanceBatch:
        """The teacher's side of an update on replay rows ``indices`` ``(S, B)``."""
        n_seeds, size = indices.shape
        flat = (indices + self._row_offsets).view(-1)
        targets = self._flat_targets.index_select(0, flat).view(n_seeds, size, -1)
        mask = self._flat_mask.index_select(0, flat).view(n_seeds, size)
        return GuidanceBatch(targets, mask, torch.from_numpy(self.weights_at(step)))
