"""k nearest neighbours of every point in its own (normalised) space, for Eq. 5.11.

Computed once per dataset (a knowledge-base entry stores its index, so a source is indexed
once, not once per target). Up to ``EXACT_MAX_ROWS`` rows, and in spaces of at most
``EXACT_MAX_DIMS`` variables, the search is exact, with scipy's k-d tree. Beyond that it is
approximate, with faiss's HNSW graph (Malkov & Yashunin, 2018):
on states written by real SAC runs a k-d tree costs about n^1.9 (their intrinsic dimension is
9-15 of HalfCheetah's 17, where a k-d tree prunes little), about half an hour for 1M rows,
while the graph indexes 1M rows in about a minute on one core with recall@2 above 0.99.
``bench/neighbours.py`` measures both on such data and chose the settings below
(``docs/simknot-core.md``).

The index also stores ``cos_d`` of Eq. 5.5-5.6 for every (point, neighbour) pair:
``cos_d(a, b) = 1 - 2 ‖a - b‖ / √N``, the target cosine of the geometry-preserving loss,
from the exact distance to each listed neighbour whichever search found it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import faiss
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from workers.core.stopping import StopCheck, StopPoller

ProgressCallback = Callable[[int, int], None]
"""Called with ``(rows done, rows in all)`` as an index is built."""

EXACT_MAX_ROWS = 100_000
"""Datasets up to this many rows get exact neighbours: every dataset of the ``cpu`` budget
(at most 60,000 rows) is indexed exactly, as before the graph existed (on real states a k-d
tree takes about 10 s at 60,000 rows, the graph 2 s with recall@2 0.996)."""

EXACT_MAX_DIMS = 8
"""Spaces of at most this many variables are searched exactly at any size: a k-d tree prunes
well there (1M HalfCheetah actions, 6 variables: 16 s exact, 66 s by the graph)."""

HNSW_LINKS = 16
"""Graph links per point (faiss's ``M``)."""

HNSW_EF_CONSTRUCTION = 20
"""Candidates kept while inserting a point."""

HNSW_EF_SEARCH = 32
"""Candidates kept while searching a point's neighbours."""

ROWS_PER_QUERY = 65_536
"""Rows inserted or queried at once: a cancel is seen, and progress reported, between two
such blocks (each row's neighbours are found independently of the blocking)."""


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
    on_progress: ProgressCallback | None = None,
) -> NeighbourIndex:
    """The k nearest neighbours of every row of ``points`` (``(n, d)``, normalised).

    Args:
        points: One row per point.
        k: Neighbours per point (Table A.2: 2).
        workers: Threads for the queries (the graph is always built on one thread, so
            the same points give the same index).
        exact_max_rows: Exact search up to this many rows, approximate beyond (unless the
            space has at most ``EXACT_MAX_DIMS`` variables: always exact).
        should_stop: Asked between blocks of ``ROWS_PER_QUERY`` rows (at most every
            ``POLL_SECONDS``).
        on_progress: Told the rows done after each block (an approximate index counts
            each row twice: inserted, then queried).

    Raises:
        StoppedError: ``should_stop`` said so before every row was indexed.
    """
    x = np.ascontiguousarray(points, dtype=np.float64)
    n, dim = x.shape
    if n <= k:
        raise ValueError(f"need more than k={k} points for {k} neighbours, got {n}")
    blocks = _Blocks(n, StopPoller(should_stop), on_progress)
    exact = n <= exact_max_rows or dim <= EXACT_MAX_DIMS
    search = _exact_hits if exact else _graph_hits
    hits = search(x, k, workers, blocks)
    indices = _drop_self(hits, k)
    return NeighbourIndex(indices, cos_d(_distances(x, indices), dim), exact)


class _Blocks:
    """Row blocks of one index build: asks to stop and reports progress between them."""

    def __init__(self, n: int, poller: StopPoller, on_progress: ProgressCallback | None) -> None:
        self.n, self._poller, self._on_progress = n, poller, on_progress
        self._passes, self._done = 1, 0

    def over(self, passes: int) -> None:
        """The build goes over the rows ``passes`` times (progress runs to ``passes · n``)."""
        self._passes = passes

    def __iter__(self) -> Iterator[slice]:
        for start in range(0, self.n, ROWS_PER_QUERY):
            self._poller.check()
            rows = slice(start, min(start + ROWS_PER_QUERY, self.n))
            yield rows
            self._done += rows.stop - rows.start
            if self._on_progress is not None:
                self._on_progress(self._done, self._passes * self.n)


def _exact_hits(x: NDArray[np.float64], k: int, workers: int, blocks: _Blocks) -> NDArray[np.int64]:
    """Each row's k + 1 nearest rows (normally itself first), by k-d tree."""
    tree = cKDTree(x)
    found = [tree.query(x[rows], k=k + 1, workers=workers)[1] for rows in blocks]
    return np.concatenate(found).astype(np.int64)


def _graph_hits(x: NDArray[np.float64], k: int, workers: int, blocks: _Blocks) -> NDArray[np.int64]:
    """Each row's k + 1 nearest rows as faiss's HNSW graph finds them."""
    data = np.ascontiguousarray(x, dtype=np.float32)
    graph = faiss.IndexHNSWFlat(data.shape[1], HNSW_LINKS)
    graph.hnsw.efConstruction = HNSW_EF_CONSTRUCTION
    graph.hnsw.efSearch = max(HNSW_EF_SEARCH, k + 1)
    blocks.over(2)
    with _faiss_threads(1):
        for rows in blocks:
            graph.add(data[rows])
    with _faiss_threads(workers):
        found = [graph.search(data[rows], k + 1)[1] for rows in blocks]
    hits = np.concatenate(found).astype(np.int64)
    return _fill_unfound(x, hits)


@contextmanager
def _faiss_threads(threads: int) -> Iterator[None]:
    """Set the OpenMP threads of faiss for a block of calls, restored after (process-wide)."""
    before = faiss.omp_get_max_threads()
    faiss.omp_set_num_threads(max(1, threads))
    try:
        yield
    finally:
        faiss.omp_set_num_threads(before)


def _fill_unfound(x: NDArray[np.float64], hits: NDArray[np.int64]) -> NDArray[np.int64]:
    """Rows where the graph search returned fewer hits than asked (``-1``), searched exactly.

    A graph search can come back short when its candidate list runs dry; with
    ``HNSW_EF_SEARCH`` candidates for k + 1 hits that is rare, and the few rows it hits are
    cheap to search exactly.
    """
    short = np.flatnonzero((hits < 0).any(axis=1))
    if len(short):
        hits = hits.copy()
        hits[short] = cKDTree(x).query(x[short], k=hits.shape[1])[1]
    return hits


def _distances(x: NDArray[np.float64], indices: NDArray[np.int64]) -> NDArray[np.float64]:
    """``‖x_i - x_j‖`` for every listed neighbour ``j`` of ``i``, a block of rows at a time."""
    distances = np.empty(indices.shape)
    for start in range(0, len(x), ROWS_PER_QUERY):
        rows = slice(start, start + ROWS_PER_QUERY)
        distances[rows] = np.linalg.norm(x[indices[rows]] - x[rows, None, :], axis=2)
    return distances


def _drop_self(indices: NDArray[np.int64], k: int) -> NDArray[np.int64]:
    """Remove each row's own index from its k + 1 hits (the last hit where it is absent)."""
    n = len(indices)
    is_self = indices == np.arange(n)[:, None]
    has_self = is_self.any(axis=1)
    # Where the point itself is among the hits drop it; elsewhere (duplicates) drop the last.
    drop = np.where(has_self, is_self.argmax(axis=1), k)
    keep = np.ones_like(indices, dtype=bool)
    keep[np.arange(n), drop] = False
    kept: NDArray[np.int64] = indices[keep].reshape(n, k)
    return kept
