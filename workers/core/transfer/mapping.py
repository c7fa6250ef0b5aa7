"""Acting in the target with a source policy through the alignments (Algorithm 2).

``a_src = π_src(f_S⁻¹(g_S(s)))`` and ``a_tgt = g_A⁻¹(f_A(a_src))``, with each space normalised
by its own dataset's bounds on the way in and out.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from workers.core.dataset import DatasetBounds
from workers.core.policies import Policy


class SpaceMap(Protocol):
    """A map between the source's and the target's normalised points, both ways.

    A learned ``SpaceAlignment``, or the identity (:mod:`workers.core.transfer.candidates`).
    """

    def y_to_x(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """Target points to source points."""
        ...

    def x_to_y(self, x: NDArray[np.floating]) -> NDArray[np.float32]:
        """Source points to target points."""
        ...

    def to(self, device: str) -> SpaceMap:
        """The map with its tensors (if any) on ``device``."""
        ...


class TransferredPolicy:
    """A source policy that acts on target observations with target actions."""

    def __init__(
        self,
        policy: Policy,
        state_alignment: SpaceMap,
        action_alignment: SpaceMap,
        source_bounds: DatasetBounds,
        target_bounds: DatasetBounds,
    ) -> None:
        self.policy = policy
        # One observation per env step: the CPU, wherever the alignment was trained.
        self.state_alignment = state_alignment.to("cpu")
        self.action_alignment = action_alignment.to("cpu")
        self.source_bounds, self.target_bounds = source_bounds, target_bounds

    def __call__(self, target_obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """Target actions (env units) for target observations ``(n, |S_tgt|)``."""
        s_y = self.target_bounds.obs.normalise(np.atleast_2d(target_obs))
        s_x = self.source_bounds.obs.denormalise(self.state_alignment.y_to_x(s_y))
        a_src = self.policy.act(s_x)
        a_x = self.source_bounds.actions.normalise(a_src)
        a_y = self.action_alignment.x_to_y(a_x)
        return self.target_bounds.actions.denormalise(a_y)


class PerSeedBehaviour:
    """Row i of the observations goes to policy i: one transferred policy per seed."""

    def __init__(self, policies: Sequence[TransferredPolicy]) -> None:
        self.policies = list(policies)

    def __call__(self, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """Actions ``(S, |A_tgt|)`` for observations ``(S, |S_tgt|)``."""
        return np.concatenate([p(obs[i : i + 1]) for i, p in enumerate(self.policies)])
