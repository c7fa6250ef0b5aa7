"""The k-NN index of Eq. 5.11 against brute force (``cdist``), duplicates and recall included."""

from pathlib import Path

import faiss
import numpy as np
import pytest
from scipy.spatial.distance import cdist

from workers.core.reba.neighbours import (
    EXACT_MAX_DIMS,
    NeighbourIndex,
    _fill_unfound,
    build_neighbour_index,
)


def _non_self_distances(points: np.ndarray) -> np.ndarray:
    d = cdist(points, points)
    d[np.arange(len(points)), np.arange(len(points))] = np.inf
    return d


def _check_against_brute_force(points: np.ndarray, index: NeighbourIndex, k: int) -> None:
    n, dim = points.shape
    assert index.indices.shape == (n, k) and index.cos_d.shape == (n, k) and index.k == k
    assert index.indices.dtype == np.int64 and index.cos_d.dtype == np.float32
    assert not (index.indices == np.arange(n)[:, None]).any()  # never the point itself
    for row in index.indices:
        assert len(set(row.tolist())) == k  # k distinct neighbours
    d = _non_self_distances(points)
    listed = np.take_along_axis(d, index.indices, axis=1)
    np.testing.assert_allclose(np.sort(listed, axis=1), np.sort(d, axis=1)[:, :k], atol=1e-12)
    np.testing.assert_allclose(index.cos_d, 1.0 - 2.0 * listed / np.sqrt(dim), atol=1e-6)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_exact_neighbours_match_brute_force(k: int) -> None:
    points = np.random.default_rng(k).random((300, 5))
    index = build_neighbour_index(points, k)
    assert index.exact is True
    _check_against_brute_force(points, index, k)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_coarse_grid_with_distance_ties(k: int) -> None:
    points = np.random.default_rng(10 + k).integers(0, 3, (300, 3)) / 2.0
    _check_against_brute_force(points, build_neighbour_index(points, k), k)


@pytest.mark.parametrize(("k", "copies"), [(1, 2), (2, 3), (2, 5), (3, 2)])
def test_duplicated_rows_are_neighbours_but_never_self(k: int, copies: int) -> None:
    unique = np.random.default_rng(4).random((60, 4))
    points = np.tile(unique, (copies, 1))  # row i repeats at i + 60, i + 120, ...
    index = build_neighbour_index(points, k)
    _check_against_brute_force(points, index, k)
    duplicates = min(k, copies - 1)
    same = index.indices[:, :duplicates] % 60 == np.arange(len(points))[:, None] % 60
    assert same.all()  # the closest neighbours are the copies, at distance 0 (cos_d = 1)
    np.testing.assert_array_equal(index.cos_d[:, :duplicates], 1.0)


def test_fewer_rows_than_neighbours_is_an_error() -> None:
    with pytest.raises(ValueError, match="more than k=2"):
        build_neighbour_index(np.zeros((2, 3)), k=2)
    assert build_neighbour_index(np.random.default_rng(0).random((3, 2)), k=2).k == 2


def test_approximate_search_beyond_exact_max_rows_keeps_high_recall() -> None:
    rng = np.random.default_rng(5)
    centres = rng.random((20, 10))  # more variables than EXACT_MAX_DIMS: the graph's turn
    points = centres[rng.integers(0, 20, 2000)] + rng.normal(0.0, 0.03, (2000, 10))
    k = 3
    index = build_neighbour_index(points, k, exact_max_rows=10)
    assert index.exact is False
    assert not (index.indices == np.arange(len(points))[:, None]).any()
    for row in index.indices:
        assert len(set(row.tolist())) == k
    d = _non_self_distances(points)
    truth = np.argsort(d, axis=1)[:, :k]
    recall = np.mean([len(set(a) & set(b)) / k for a, b in zip(index.indices, truth, strict=True)])
    assert recall >= 0.95
    # cos_d comes from the exact distance to each listed neighbour, whoever found it.
    listed = np.take_along_axis(d, index.indices, axis=1)
    np.testing.assert_allclose(index.cos_d, 1.0 - 2.0 * listed / np.sqrt(10), atol=1e-6)
    assert build_neighbour_index(points, k, exact_max_rows=2000).exact is True


def test_approximate_index_is_the_same_for_the_same_points_and_leaves_faiss_threads() -> None:
    points = np.random.default_rng(7).random((3000, 10))
    threads = faiss.omp_get_max_threads()
    first = build_neighbour_index(points, 2, workers=2, exact_max_rows=0)
    second = build_neighbour_index(points, 2, workers=1, exact_max_rows=0)
    np.testing.assert_array_equal(first.indices, second.indices)
    assert faiss.omp_get_max_threads() == threads


def test_a_space_of_few_variables_is_searched_exactly_at_any_size() -> None:
    points = np.random.default_rng(10).random((3000, EXACT_MAX_DIMS))
    index = build_neighbour_index(points, 2, exact_max_rows=10)
    assert index.exact is True
    _check_against_brute_force(points, index, 2)
    wider = np.random.default_rng(10).random((3000, EXACT_MAX_DIMS + 1))
    assert build_neighbour_index(wider, 2, exact_max_rows=10).exact is False


def test_rows_the_graph_left_short_are_searched_exactly() -> None:
    points = np.random.default_rng(8).random((200, 3))
    exact = build_neighbour_index(points, 2)
    hits = np.concatenate([np.arange(200)[:, None], exact.indices], axis=1)
    broken = hits.copy()
    broken[[3, 50], 1:] = -1
    np.testing.assert_array_equal(_fill_unfound(points, broken)[[3, 50], 1:], hits[[3, 50], 1:])
    np.testing.assert_array_equal(_fill_unfound(points, hits), hits)


@pytest.mark.parametrize(("exact_max_rows", "passes"), [(10_000, 1), (0, 2)])
def test_progress_counts_every_row_of_every_pass(
    monkeypatch: pytest.MonkeyPatch, exact_max_rows: int, passes: int
) -> None:
    monkeypatch.setattr("workers.core.reba.neighbours.ROWS_PER_QUERY", 300)
    reports: list[tuple[int, int]] = []
    points = np.random.default_rng(9).random((1000, 10))
    build_neighbour_index(
        points, 2, exact_max_rows=exact_max_rows, on_progress=lambda *r: reports.append(r)
    )
    assert reports[-1] == (passes * 1000, passes * 1000)
    assert len(reports) == 4 * passes
    assert [done for done, _ in reports] == sorted(done for done, _ in reports)


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    points = np.random.default_rng(6).random((50, 10))
    for exact_max_rows in (10, 100):
        index = build_neighbour_index(points, 2, exact_max_rows=exact_max_rows)
        path = index.save(tmp_path / "sub" / f"n{exact_max_rows}.npz")
        loaded = NeighbourIndex.load(path)
        assert loaded.exact is index.exact
        assert loaded.indices.dtype == np.int64 and loaded.cos_d.dtype == np.float32
        np.testing.assert_array_equal(loaded.indices, index.indices)
        np.testing.assert_array_equal(loaded.cos_d, index.cos_d)
