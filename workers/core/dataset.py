"""A task's dataset: its whole replay data, in the ``.npz`` format the knowledge base stores.

Keys: ``obs, actions, rewards, next_obs, terminated, truncated`` (float32 / bool), one row per
transition in the order it happened, actions in the environment's own units. The file also
holds ``bounds``: a JSON string with the normalisation bounds of observations, actions and
rewards and, per variable, whether each came from the space or from the data.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from workers.core.envs.bounds import Bounds, bounds_from
from workers.core.envs.factory import SpaceInfo

DATASET_KEYS = ("obs", "actions", "rewards", "next_obs", "terminated", "truncated")


@dataclass(frozen=True)
class DatasetBounds:
    """Normalisation bounds of a dataset's observations, actions and rewards."""

    obs: Bounds
    actions: Bounds
    rewards: Bounds

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            name: {"low": b.low.tolist(), "high": b.high.tolist(), "source": list(b.source)}
            for name, b in (("obs", self.obs), ("actions", self.actions), ("rewards", self.rewards))
        }

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> DatasetBounds:
        """Inverse of :meth:`to_dict`."""

        def one(v: dict[str, Any]) -> Bounds:
            return Bounds(
                np.asarray(v["low"], np.float64),
                np.asarray(v["high"], np.float64),
                tuple(v["source"]),
            )

        return cls(one(values["obs"]), one(values["actions"]), one(values["rewards"]))


@dataclass(frozen=True)
class Dataset:
    """Transitions ``(s, a, r, s', terminated, truncated)``, one row each."""

    obs: NDArray[np.float32]
    actions: NDArray[np.float32]
    rewards: NDArray[np.float32]
    next_obs: NDArray[np.float32]
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    bounds: DatasetBounds | None = None

    def __post_init__(self) -> None:
        n = len(self.obs)
        for key in DATASET_KEYS:
            if len(getattr(self, key)) != n:
                raise ValueError(
                    f"dataset field {key!r} has {len(getattr(self, key))} rows, expected {n}"
                )

    def __len__(self) -> int:
        return len(self.obs)

    def with_bounds(self, obs_space: SpaceInfo, action_space: SpaceInfo) -> Dataset:
        """This dataset with its normalisation bounds computed (spaces first, data else)."""
        states = np.concatenate([self.obs, self.next_obs])
        bounds = DatasetBounds(
            obs=bounds_from(_array(obs_space.low), _array(obs_space.high), states),
            actions=bounds_from(_array(action_space.low), _array(action_space.high), self.actions),
            rewards=bounds_from(None, None, self.rewards.reshape(-1, 1)),
        )
        return Dataset(
            self.obs,
            self.actions,
            self.rewards,
            self.next_obs,
            self.terminated,
            self.truncated,
            bounds,
        )

    def with_data_bounds(self) -> Dataset:
        """This dataset with bounds from its own data: each variable's minimum and maximum.

        For a dataset whose spaces are unknown (one brought from elsewhere without
        ``bounds``): the format's rule, the space where finite and else the data's, with no
        space. Each variable's ``source`` is recorded as ``"data"``.
        """
        states = np.concatenate([self.obs, self.next_obs])
        bounds = DatasetBounds(
            obs=bounds_from(None, None, states),
            actions=bounds_from(None, None, self.actions),
            rewards=bounds_from(None, None, self.rewards.reshape(-1, 1)),
        )
        return replace(self, bounds=bounds)

    def head(self, n: int) -> Dataset:
        """The first ``n`` transitions (e.g. the initial sampling period of Algorithm 1)."""
        fields = {key: getattr(self, key)[:n] for key in DATASET_KEYS}
        return Dataset(**fields, bounds=self.bounds)

    def take(self, rows: NDArray[np.integer]) -> Dataset:
        """The transitions at ``rows`` (in that order), with the same bounds."""
        fields = {key: getattr(self, key)[rows] for key in DATASET_KEYS}
        return Dataset(**fields, bounds=self.bounds)

    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` file (compressed) and return its path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, Any] = {key: getattr(self, key) for key in DATASET_KEYS}
        if self.bounds is not None:
            arrays["bounds"] = np.asarray(json.dumps(self.bounds.to_dict()))
        with path.open("wb") as f:
            np.savez_compressed(f, **arrays)
        return path

    @staticmethod
    def load_bounds(path: str | Path) -> DatasetBounds | None:
        """Only the bounds of a dataset written by :meth:`save` (its arrays stay on disk)."""
        with np.load(path, allow_pickle=False) as data:
            return _bounds_of(data)

    @classmethod
    def load(cls, path: str | Path) -> Dataset:
        """Read a dataset written by :meth:`save` (no pickles are loaded)."""
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in DATASET_KEYS if k not in data]
            if missing:
                raise ValueError(f"{path}: not a dataset, missing {', '.join(missing)}")
            bounds = _bounds_of(data)
            return cls(
                obs=data["obs"].astype(np.float32),
                actions=data["actions"].astype(np.float32),
                rewards=data["rewards"].astype(np.float32),
                next_obs=data["next_obs"].astype(np.float32),
                terminated=data["terminated"].astype(bool),
                truncated=data["truncated"].astype(bool),
                bounds=bounds,
            )


def _array(values: tuple[float, ...] | None) -> NDArray[np.float64] | None:
    return None if values is None else np.asarray(values, dtype=np.float64)


def _bounds_of(data: Any) -> DatasetBounds | None:
    """The ``bounds`` member of an open dataset file, if it has one."""
    if "bounds" not in data:
        return None
    return DatasetBounds.from_dict(json.loads(str(data["bounds"])))
