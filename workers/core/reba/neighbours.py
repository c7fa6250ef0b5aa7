"""k nearest neighbours of every point in its own (normalised) space, for Eq. 5.11.

Computed once per dataset (a knowledge-base entry stores its index, so a source is indexed
once, not once per target) with a k-d tree. Up to ``EXACT_MAX_ROWS`` rows the search is
exact; beyond that it is approximate with ``eps`` (every returned neighbour is within
``(1 + eps)`` of the true k-th distance: scipy's ``cKDTree.query(eps=...)``), and
``bench/reba.py`` measures its recall.

The index also stores ``cos_d`` of Eq. 5.5-5.6 for every (point, neighbour) pair:
``cos_d(a, b) = 1 - 2 ‖a - b‖ / √N``, the target cosine of the geometry-preserving loss.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from workers.core.stopping import StopCheck, StopPoller

EXACT_MAX_ROWS = 2_000_000
"""Datasets up to this many rows get exact neighbours."""

APPROXIMATE_EPS = 0.5
"""Relative distance slack of the approximate search beyond ``EXACT_MAX_ROWS``."""

ROWS_PER_QUERY = 65_536
"""Rows queried at once: a cancel is seen between two such blocks (each row's neighbours are
found independently, so the blocks give the same index as one query)."""


@dataclass(frozen=True)
class NeighbourIndex:
    """Each point's k nearest other points and the Eq. 5.5 target cosines.

    Attributes:
        indices: ``(n, k)`` row indices of the neighbours (never the point itself).
        cos_d: ``(n, k)`` float32, ``1 - 2 d / √N`` with ``d`` the Euclidean distance.
        exact: Whether the search was exact.
    """

    indices: NDArray[np.int64]
    cos_d: NDArray[np.float32]
    exact: bool

    @property
    def k(self) -> int:
        """Neighbours per point."""
        return int(self.indices.shape[1])

    def save(self, path: str | Path) -> Path:
        """Write as ``.npz``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            np.savez(f, indices=self.indices, cos_d=self.cos_d, exact=np.asarray(self.exact))
        return path

    @classmethod
    def load(cls, path: str | Path) -> NeighbourIndex:
        """Read what :meth:`save` wrote."""
        with np.load(path, allow_pickle=False) as data:
            return cls(
                data["indices"].astype(np.int64),
                data["cos_d"].astype(np.float32),
                bool(data["exact"]),
            )


def cos_d(distance: NDArray[np.floating], dim: int) -> NDArray[np.float32]:
    """Eq. 5.5-5.6: the cosine a pair at Euclidean ``distance`` should keep in latent space."""
    target: NDArray[np.float32] = 1.0 - 2.0 * np.asarray(distance, np.float64) / np.sqrt(dim)
    return target.astype(np.float32)


def build_neighbour_index(
    points: NDArray[np.floating],
    k: int = 2,
    workers: int = 1,
    exact_max_rows: int = EXACT_MAX_ROWS,
    should_stop: StopCheck | None = None,
) -> NeighbourIndex:
    """The k nearest neighbours of every row of ``points`` (``(n, d)``, normalised).

    Args:
        points: One row per point.
        k: Neighbours per point (Table A.2: 2).
        workers: Threads for the queries.
        exact_max_rows: Exact search up to this many rows, approximate beyond.
        should_stop: Asked between blocks of ``ROWS_PER_QUERY`` rows (at most every
            ``POLL_SECONDS``).

    Raises:
        StoppedError: ``should_stop`` said so before every row was indexed.
    """
    x = np.ascontiguousarray(points, dtype=np.float64)
    n, dim = x.shape
    if n <= k:
        raise ValueError(f"need more than k={k} points for {k} neighbours, got {n}")
    exact = n <= exact_max_rows
    tree = cKDTree(x)
    poller = StopPoller(should_stop)
    blocks = []
    for start in range(0, n, ROWS_PER_QUERY):
        poller.check()
        # k + 1: the closest hit is normally the point itself (or a duplicate at distance 0).
        blocks.append(
            tree.query(
                x[start : start + ROWS_PER_QUERY],
                k=k + 1,
                eps=0.0 if exact else APPROXIMATE_EPS,
                workers=workers,
            )
        )
    distances = np.concatenate([d for d, _ in blocks])
    indices, distances = _drop_self(np.concatenate([i for _, i in blocks]), distances, k)
    return NeighbourIndex(indices.astype(np.int64), cos_d(distances, dim), exact)


def _drop_self(
    indices: NDArray[np.int64], distances: NDArray[np.float64], k: int
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Remove each row's own index from its k + 1 hits (the last hit where it is absent)."""
    n = len(indices)
    is_self = indices == np.arange(n)[:, None]
    has_self = is_self.any(axis=1)
    # Where the point itself is among the hits drop it; elsewhere (duplicates) drop the last.
    drop = np.where(has_self, is_self.argmax(axis=1), k)
    keep = np.ones_like(indices, dtype=bool)
    keep[np.arange(n), drop] = False
    return indices[keep].reshape(n, k), distances[keep].reshape(n, k)
