"""What Eq. 5.12 gives with hand-made maps in place of the learned alignment.

A score means something only beside these, computed with the same target data and models:

* ``collapse``: every target state mapped to the source's mean state and every target action
  to its mean action (what a collapsed alignment does). A learned alignment that scores no
  better has told the similarity nothing about the states: the score is then a property of
  the reward models' distributions.
* ``uniform``: states and actions drawn uniformly from the source's normalised box, off the
  data (a lower reference).
* ``identity``: the target's own points in normalised units (``x = y``; only where the spaces
  have the same sizes): every variable to itself, the target's data range stretched onto the
  source's (each side is normalised with its own dataset's bounds, and MuJoCo's state bounds
  are the data's);
* ``identity_env``: the target's own points in the environment's units
  (``x = norm_X(denorm_Y(y))``; same condition): the map through which a source policy acts
  on a twin exactly as on its own task.

``identity_env`` is also the candidate map that competes with the learned alignment
(:mod:`workers.core.transfer.candidates`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from workers.core.dataset import DatasetBounds
from workers.core.envs.bounds import Bounds
from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import Regressors
from workers.core.seeding import Stream, derive_seed
from workers.core.similarity.dynamics import TargetToSource, dynamics_similarity
from workers.core.stopping import StopCheck

REFERENCE_KEY = 5_120_000
"""Splits the uniform maps' random stream from the other uses of a seed."""


class ConstantMap:
    """Every target point to one source point.

    Given a ``target_point``, every source point maps back to it too: a collapsed map that a
    policy can act through.
    """

    def __init__(
        self, point: NDArray[np.floating], target_point: NDArray[np.floating] | None = None
    ) -> None:
        self.point = np.asarray(point, dtype=np.float32)
        self.target_point = None if target_point is None else np.asarray(target_point, np.float32)

    def y_to_x(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """``point`` once per row of ``y``."""
        return np.tile(self.point, (len(y), 1))

    def x_to_y(self, x: NDArray[np.floating]) -> NDArray[np.float32]:
        """``target_point`` once per row of ``x``."""
        if self.target_point is None:
            raise ValueError("this constant map has no target point to map back to")
        return np.tile(self.target_point, (len(x), 1))

    def to(self, device: str) -> ConstantMap:
        """Itself: it holds no tensors."""
        return self


class UniformMap:
    """Every target point to a fresh uniform point of the source's ``[0, 1]^dim`` box."""

    def __init__(self, dim: int, seed: int) -> None:
        self.dim = dim
        self.rng = np.random.default_rng(derive_seed(seed, Stream.EVALUATION, REFERENCE_KEY))

    def y_to_x(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """One uniform point per row of ``y``."""
        return self.rng.random((len(y), self.dim), dtype=np.float32)


class IdentityMap:
    """Normalised target points unchanged (same-sized spaces), both ways.

    Like every map here it maps normalised points, as a learned ``SpaceAlignment`` does, so
    Algorithm 2 can act through it (:mod:`workers.core.transfer.candidates`).
    """

    def y_to_x(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """``y`` as float32."""
        return np.asarray(y, dtype=np.float32)

    def x_to_y(self, x: NDArray[np.floating]) -> NDArray[np.float32]:
        """``x`` as float32."""
        return np.asarray(x, dtype=np.float32)

    def to(self, device: str) -> IdentityMap:
        """Itself: the identity holds no tensors."""
        return self


class EnvIdentityMap:
    """Target points unchanged in environment units (same-sized spaces), both ways."""

    def __init__(self, source: Bounds, target: Bounds) -> None:
        if len(source.low) != len(target.low):
            raise ValueError(
                f"the identity maps spaces of one size, not {len(target.low)} to {len(source.low)}"
            )
        self.source, self.target = source, target

    def y_to_x(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """Normalised target points to the same env-unit points, normalised as the source's."""
        return self.source.normalise(self.target.denormalise(y))

    def x_to_y(self, x: NDArray[np.floating]) -> NDArray[np.float32]:
        """Inverse of :meth:`y_to_x`."""
        return self.target.normalise(self.source.denormalise(x))

    def to(self, device: str) -> EnvIdentityMap:
        """Itself: the identity holds no tensors."""
        return self


def env_identity_maps(
    source: DatasetBounds, target: DatasetBounds
) -> tuple[EnvIdentityMap, EnvIdentityMap] | None:
    """The env-unit identity of states and of actions (``None``: spaces of other sizes).

    The references, the screening (both through :func:`data_identity_maps`) and Algorithm 2
    all build it here.
    """
    if (len(source.obs.low), len(source.actions.low)) != (
        len(target.obs.low),
        len(target.actions.low),
    ):
        return None
    return EnvIdentityMap(source.obs, target.obs), EnvIdentityMap(source.actions, target.actions)


def data_identity_maps(
    source: PreparedData, target: PreparedData
) -> tuple[EnvIdentityMap, EnvIdentityMap] | None:
    """:func:`env_identity_maps` between two datasets whose points have the same sizes."""
    if (source.obs_dim, source.act_dim) != (target.obs_dim, target.act_dim):
        return None
    return env_identity_maps(source.bounds, target.bounds)


def reference_scores(
    source: PreparedData,
    target: PreparedData,
    source_models: Regressors,
    target_models: Regressors,
    n_actions: int = 10,
    seed: int = 0,
    should_stop: StopCheck | None = None,
) -> dict[str, float]:
    """Eq. 5.12 of ``target`` against ``source``'s models with the reference maps.

    Raises:
        StoppedError: ``should_stop`` said so (see ``dynamics_similarity``).
    """
    maps: dict[str, tuple[TargetToSource, TargetToSource]] = {
        "collapse": (ConstantMap(source.obs.mean(axis=0)), ConstantMap(source.actions.mean(0))),
        "uniform": (UniformMap(source.obs_dim, seed), UniformMap(source.act_dim, seed + 1)),
    }
    env_identity = data_identity_maps(source, target)
    if env_identity is not None:
        maps["identity"] = (IdentityMap(), IdentityMap())
        maps["identity_env"] = env_identity
    return {
        name: dynamics_similarity(
            target, states, actions, source_models, target_models, n_actions, seed, should_stop
        ).score
        for name, (states, actions) in maps.items()
    }
