"""A dataset made ready for alignment: normalised to [0, 1] and indexed.

``prepare`` normalises observations (``obs`` and ``next_obs`` with the same bounds), actions
and rewards with the dataset's recorded bounds (the space's where finite, else the data's:
:mod:`workers.core.envs.bounds`) and builds the k-nearest-neighbour index of the states and of
the actions (Eq. 5.11). A knowledge-base entry stores the index, so a source is indexed once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import NDArray

from workers.core.dataset import Dataset, DatasetBounds
from workers.core.reba.neighbours import NeighbourIndex, build_neighbour_index
from workers.core.stopping import StopCheck


@dataclass(frozen=True)
class PreparedData:
    """Normalised arrays of a dataset plus its neighbour indices."""

    obs: NDArray[np.float32]
    actions: NDArray[np.float32]
    rewards: NDArray[np.float32]
    next_obs: NDArray[np.float32]
    bounds: DatasetBounds
    state_neighbours: NeighbourIndex | None
    action_neighbours: NeighbourIndex | None

    def __len__(self) -> int:
        return len(self.obs)

    @property
    def obs_dim(self) -> int:
        """Number of state variables."""
        return int(self.obs.shape[1])

    @property
    def act_dim(self) -> int:
        """Number of action variables."""
        return int(self.actions.shape[1])

    def state_action(self) -> NDArray[np.float32]:
        """``[s, a]`` rows: the models' input."""
        return np.concatenate([self.obs, self.actions], axis=1)


def normalise(dataset: Dataset) -> tuple[NDArray[np.float32], ...]:
    """``(obs, actions, rewards, next_obs)`` of ``dataset`` mapped to [0, 1]."""
    if dataset.bounds is None:
        raise ValueError("the dataset has no normalisation bounds (Dataset.with_bounds)")
    b = dataset.bounds
    return (
        b.obs.normalise(dataset.obs),
        b.actions.normalise(dataset.actions),
        b.rewards.normalise(dataset.rewards.reshape(-1, 1))[:, 0],
        b.obs.normalise(dataset.next_obs),
    )


def prepare(
    dataset: Dataset,
    k: int = 2,
    workers: int = 1,
    state_neighbours: NeighbourIndex | None = None,
    action_neighbours: NeighbourIndex | None = None,
    index: bool = True,
    should_stop: StopCheck | None = None,
    on_progress: Callable[[str, int, int], None] | None = None,
) -> PreparedData:
    """Normalise ``dataset`` and build (or reuse) its neighbour indices.

    Args:
        dataset: Transitions with bounds.
        k: Neighbours per point.
        workers: Threads for the neighbour queries.
        state_neighbours: A stored index of the states, reused instead of rebuilt.
        action_neighbours: A stored index of the actions.
        index: Build missing indices (``False``: leave them ``None``).
        should_stop: Asked while indexing (see ``build_neighbour_index``).
        on_progress: Told ``("states" | "actions", rows done, rows in all)`` while each
            index is built.

    Raises:
        StoppedError: ``should_stop`` said so before the indices were built.
    """
    obs, actions, rewards, next_obs = normalise(dataset)

    def indexed(points: NDArray[np.float32], space: str) -> NeighbourIndex:
        report = None if on_progress is None else partial(on_progress, space)
        return build_neighbour_index(
            points, k, workers, should_stop=should_stop, on_progress=report
        )

    if index and state_neighbours is None:
        state_neighbours = indexed(obs, "states")
    if index and action_neighbours is None:
        action_neighbours = indexed(actions, "actions")
    assert dataset.bounds is not None
    return PreparedData(
        obs, actions, rewards, next_obs, dataset.bounds, state_neighbours, action_neighbours
    )
