"""One replay buffer per seed, stored side by side so one gather serves all seeds."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor


class ReplayBatch(NamedTuple):
    """A sampled batch for S seeds; every field is ``(S, B, ...)``."""

    obs: Tensor
    actions: Tensor
    """Actions in the policy's [-1, 1] units."""
    rewards: Tensor
    next_obs: Tensor
    terminated: Tensor
    """1.0 where the episode ended in a terminal state (no bootstrap), else 0.0."""


class BatchedReplayBuffer:
    """S ring buffers of ``(s, a, r, s', terminated, truncated)`` rows, filled in lockstep.

    Rows live in one float32 numpy array ``(S, capacity, width)`` (cheap writes from the env
    loop) that torch reads without copying (one ``index_select`` per batch).
    """

    def __init__(self, n_seeds: int, capacity: int, obs_dim: int, act_dim: int) -> None:
        self.n_seeds, self.capacity = n_seeds, capacity
        self.obs_dim, self.act_dim = obs_dim, act_dim
        o, a = obs_dim, act_dim
        self.obs_cols = slice(0, o)
        self.act_cols = slice(o, o + a)
        self.rew_col = o + a
        self.next_obs_cols = slice(o + a + 1, 2 * o + a + 1)
        self.term_col = 2 * o + a + 1
        self.trunc_col = 2 * o + a + 2
        self.width = 2 * o + a + 3
        self.storage: NDArray[np.float32] = np.zeros((n_seeds, capacity, self.width), np.float32)
        self._flat = torch.from_numpy(self.storage).view(n_seeds * capacity, self.width)
        self._row_offsets = (torch.arange(n_seeds) * capacity).unsqueeze(1)
        self.ptr = 0
        self.size = 0
        self.total_added = 0

    def add(
        self,
        obs: NDArray[np.floating],
        actions: NDArray[np.floating],
        rewards: NDArray[np.floating],
        next_obs: NDArray[np.floating],
        terminated: NDArray[np.bool_],
        truncated: NDArray[np.bool_],
    ) -> None:
        """Append one transition per seed (each argument is ``(S, ...)``)."""
        row = self.storage[:, self.ptr]
        row[:, self.obs_cols] = obs
        row[:, self.act_cols] = actions
        row[:, self.rew_col] = rewards
        row[:, self.next_obs_cols] = next_obs
        row[:, self.term_col] = terminated
        row[:, self.trunc_col] = truncated
        self.ptr = (self.ptr + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.total_added += 1

    def sample(self, indices: Tensor) -> ReplayBatch:
        """Rows ``indices`` (``(S, B)``, each in ``[0, size)``) of each seed's buffer."""
        n_seeds, batch = indices.shape
        rows = self._flat.index_select(0, (indices + self._row_offsets).view(-1))
        rows = rows.view(n_seeds, batch, self.width)
        return ReplayBatch(
            obs=rows[..., self.obs_cols],
            actions=rows[..., self.act_cols],
            rewards=rows[..., self.rew_col],
            next_obs=rows[..., self.next_obs_cols],
            terminated=rows[..., self.term_col],
        )

    def chronological(self, seed_index: int) -> NDArray[np.float32]:
        """One seed's rows, oldest first (``(size, width)``)."""
        rows: NDArray[np.float32] = self.storage[seed_index]
        if self.size < self.capacity:
            return rows[: self.size].copy()
        return np.concatenate([rows[self.ptr :], rows[: self.ptr]])

    def state_dict(self) -> dict[str, Tensor | int]:
        """The filled rows and the ring's position (what a checkpoint saves)."""
        return {
            "rows": torch.from_numpy(self.storage[:, : self.size].copy()),
            "ptr": self.ptr,
            "size": self.size,
            "total_added": self.total_added,
        }

    def load_state_dict(self, state: dict[str, Tensor | int]) -> None:
        """Restore what :meth:`state_dict` saved."""
        rows = state["rows"]
        assert isinstance(rows, Tensor)
        size = int(state["size"])
        if rows.shape != (self.n_seeds, size, self.width) or size > self.capacity:
            raise ValueError(f"replay rows of shape {tuple(rows.shape)} do not fit this buffer")
        self.storage[:, :size] = rows.numpy()
        self.ptr, self.size = int(state["ptr"]), size
        self.total_added = int(state["total_added"])
