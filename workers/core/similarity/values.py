"""Value-based inter-task similarity for tasks with discrete spaces (Chapter 4, Section 4.1).

A Q table ``Q ∈ ℝ^{|S|×|A|}`` is summarised by label histograms that do not depend on the
sizes of its spaces. Every row of Q is clustered by value into k clusters (matrix L, Eq. 4.2)
and so is every column (matrix C, Eq. 4.3), cluster ids sorted by ascending centroid so that a
higher label means a higher value within that row or column. ``F`` (|A|×k, Eq. 4.4) holds each
action's normalised label histogram over its column of L, ``G`` (|S|×k, Eq. 4.5) each state's
over its row of C. Two tables are compared through the intersections of their histograms
(Eqs. 4.6-4.8), and the task similarity is the mean of an intersection matrix (Eq. 4.9).

Clustering is 1-D k-means (the seed used K-means with k = 3), run on every row independently:

* Rows with **at most k distinct values** (e.g. the all-zero row of an unvisited state, or any
  row shorter than k, such as |A| = 2 with k = 3) are not clustered: each entry's label is the
  rank of its value among the row's distinct values (0 for the smallest). That is the exact
  k-means optimum (zero inertia, one cluster per distinct value, the unused clusters empty) with
  its clusters labelled in ascending order, so a constant row is labelled all 0.
* Other rows start from the distinct values at quantiles ``(i + 0.5) / k`` of the row's sorted
  distinct values ``u``: centroid ``i`` is ``u[⌊(2i + 1) d / 2k⌋]`` with ``d = |u| > k``, so
  the k starting centroids are distinct points of the row. Lloyd's algorithm then runs until no
  label changes (at most ``MAX_ITERATIONS`` updates); an assignment tie goes to the lower
  centroid and an empty cluster keeps its previous centroid.

``method="batched"`` runs Lloyd's algorithm on all rows at once (vectorised, looping only over
iterations); ``method="sklearn"`` fits ``sklearn.cluster.KMeans`` row by row from the same
starting centroids (the seed's reference implementation). The two agree except where Lloyd's
algorithm empties a cluster: scikit-learn then moves it to a far point, the batched version
keeps it where it was (in 1-D this needs a cluster mean to fall in an empty gap between its
neighbours' midpoints, which is rare).

Nothing here touches global state; scikit-learn is imported only by ``method="sklearn"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

Method = Literal["batched", "sklearn"]
METHODS: tuple[Method, ...] = ("batched", "sklearn")
MAX_ITERATIONS = 300
"""Cap on Lloyd updates per row (1-D k-means nearly always stabilises in a handful)."""


def check_q_table(values: np.ndarray, name: str = "q") -> np.ndarray:
    """A validated Q table (or histogram matrix): 2-D, non-empty, real and finite.

    Args:
        values: The array to check.
        name: Its name in error messages.

    Returns:
        ``values`` as an array; floating dtypes are kept, integer ones become float64.

    Raises:
        ValueError: If it is not 2-D, is empty, is not real-valued or holds NaN or infinity.
    """
    array = np.asarray(values)
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{name} must hold real numbers, not dtype {array.dtype}")
    if array.ndim != 2:
        raise ValueError(f"{name} must be 2-D, not {array.ndim}-D with shape {array.shape}")
    if array.size == 0:
        raise ValueError(f"{name} must not be empty, its shape is {array.shape}")
    if array.dtype.kind != "f":
        array = array.astype(np.float64)
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, it holds NaN or infinity")
    return array


def _check_k(k: int) -> None:
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise ValueError(f"k must be an integer of at least 1, not {k!r}")


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, not {method!r}")


def _distinct_ranks(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per row: each entry's rank among the row's distinct values, and the sorted row.

    Returns:
        ``(ranks, n_distinct, sorted_values, sorted_ranks)`` with ranks ``(n, m)`` in the
        entries' own order, ``n_distinct`` ``(n,)``, and the row-sorted values and ranks.
    """
    order = np.argsort(x, axis=1, kind="stable")
    sorted_values = np.take_along_axis(x, order, axis=1)
    new_value = np.ones(x.shape, dtype=bool)
    new_value[:, 1:] = sorted_values[:, 1:] != sorted_values[:, :-1]
    sorted_ranks = np.cumsum(new_value, axis=1) - 1
    ranks = np.empty_like(sorted_ranks)
    np.put_along_axis(ranks, order, sorted_ranks, axis=1)
    return ranks, sorted_ranks[:, -1] + 1, sorted_values, sorted_ranks


def _initial_centroids(
    sorted_values: np.ndarray, sorted_ranks: np.ndarray, n_distinct: np.ndarray, k: int
) -> np.ndarray:
    """Centroid i of each row: its distinct value of rank ``⌊(2i + 1) d / 2k⌋`` (``d > k``).

    Ascending and pairwise distinct, since consecutive ranks are ``d / k > 1`` apart.
    """
    i = np.arange(k)
    wanted = ((2 * i + 1)[None, :] * n_distinct[:, None]) // (2 * k)  # (n, k)
    # The first sorted position holding rank r is the number of entries of lower rank.
    position = (sorted_ranks[:, :, None] < wanted[:, None, :]).sum(axis=1)
    return np.take_along_axis(sorted_values, position, axis=1)


def _sorted_labels(ids: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """Relabel cluster ids ``(n, m)`` by the rank of their centroid ``(n, k)`` in its row.

    The sorting rule after Eq. 4.3: ``Centroid(k) <= Centroid(l)`` for labels ``k < l``.
    """
    rank = np.argsort(np.argsort(centroids, axis=1, kind="stable"), axis=1, kind="stable")
    return np.take_along_axis(rank, ids, axis=1)


def _assign(x: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """Eq. 4.2: the nearest centroid of every entry; ties to the lower (earlier) centroid."""
    labels = np.zeros(x.shape, dtype=np.intp)
    best = np.abs(x - centroids[:, :1])
    for cluster in range(1, centroids.shape[1]):  # (n, m) slabs, never (n, m, k)
        distance = np.abs(x - centroids[:, cluster, None])
        closer = distance < best  # strictly: a tie stays with the earlier centroid
        labels[closer] = cluster
        np.minimum(best, distance, out=best)
    return labels


def _lloyd_batched(x: np.ndarray, init: np.ndarray) -> np.ndarray:
    """Lloyd's algorithm on every row of ``x`` at once; sorted labels ``(n, m)``."""
    k = init.shape[1]
    centroids = init.copy()
    labels = _assign(x, centroids)
    active = np.arange(len(x))  # rows whose labels changed in the last update
    for _ in range(MAX_ITERATIONS):
        xa, la, ca = x[active], labels[active], centroids[active]
        # Cluster sums and sizes of every active row in one pass: bin = row · k + label.
        bins = (la + k * np.arange(len(active))[:, None]).ravel()
        sums = np.bincount(bins, weights=xa.ravel(), minlength=ca.size).reshape(ca.shape)
        counts = np.bincount(bins, minlength=ca.size).reshape(ca.shape)
        # An empty cluster keeps its previous centroid.
        ca = np.where(counts > 0, sums / np.maximum(counts, 1), ca)
        new = _assign(xa, ca)
        centroids[active] = ca
        changed = (new != la).any(axis=1)
        labels[active] = new
        active = active[changed]
        if active.size == 0:
            break
    return _sorted_labels(labels, centroids)


def _kmeans_sklearn(x: np.ndarray, init: np.ndarray) -> np.ndarray:
    """The reference: ``sklearn.cluster.KMeans`` row by row, then sorted labels ``(n, m)``."""
    from sklearn.cluster import KMeans

    k = init.shape[1]
    labels = np.empty(x.shape, dtype=np.intp)
    for row, (values, start) in enumerate(zip(x, init, strict=True)):
        model = KMeans(
            n_clusters=k,
            init=start[:, None],
            n_init=1,
            max_iter=MAX_ITERATIONS,
            tol=0.0,  # run until no label changes, like the batched version
            algorithm="lloyd",
            random_state=0,
        ).fit(values[:, None])
        ids = np.asarray(model.labels_, dtype=np.intp)[None, :]
        centroids = np.asarray(model.cluster_centers_, dtype=np.float64)[:, 0][None, :]
        labels[row] = _sorted_labels(ids, centroids)[0]
    return labels


def cluster_labels(values: np.ndarray, k: int = 3, method: Method = "batched") -> np.ndarray:
    """Eqs. 4.2-4.3: 1-D k-means on every row of ``values``, labels sorted by centroid.

    Label ``l`` of a row is its cluster with the ``l``-th smallest centroid, so higher values
    get higher labels. Rows with at most k distinct values are labelled by the rank of each
    value among the row's distinct values (a constant row: all 0); see the module docstring.

    Args:
        values: ``(n, m)`` real, finite; each row is clustered on its own.
        k: Number of clusters.
        method: ``"batched"`` (vectorised Lloyd) or ``"sklearn"`` (``KMeans`` per row).

    Returns:
        Integer labels in ``0..k-1``, shape ``(n, m)``.

    Raises:
        ValueError: On an invalid table, ``k`` or ``method``.
    """
    x = check_q_table(values, "values").astype(np.float64, copy=False)
    _check_k(k)
    _check_method(method)
    ranks, n_distinct, sorted_values, sorted_ranks = _distinct_ranks(x)
    labels = ranks.astype(np.intp)  # the rule for rows with <= k distinct values
    rows = np.flatnonzero(n_distinct > k)
    if rows.size:
        init = _initial_centroids(sorted_values[rows], sorted_ranks[rows], n_distinct[rows], k)
        cluster = _lloyd_batched if method == "batched" else _kmeans_sklearn
        labels[rows] = cluster(x[rows], init)
    return labels


def _histograms(labels: np.ndarray, k: int) -> np.ndarray:
    """Row-wise normalised label counts: ``(r, n)`` labels → ``(r, k)`` frequencies."""
    r, n = labels.shape
    flat = (labels + k * np.arange(r)[:, None]).ravel()
    counts = np.bincount(flat, minlength=r * k).reshape(r, k)
    return np.asarray(counts / n, dtype=np.float64)


def label_histograms(
    q: np.ndarray, k: int = 3, method: Method = "batched"
) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 4.4-4.5: the action-label histograms F and state-label histograms G of a Q table.

    Args:
        q: ``Q ∈ ℝ^{|S|×|A|}``.
        k: Number of clusters.
        method: How ``cluster_labels`` clusters.

    Returns:
        ``(F, G)``: ``F`` ``(|A|, k)`` with ``F[i, l]`` the share of label ``l`` in column ``i``
        of L (row-wise labels); ``G`` ``(|S|, k)`` with ``G[i, l]`` the share of label ``l`` in
        row ``i`` of C (column-wise labels).

    Raises:
        ValueError: On an invalid table, ``k`` or ``method``.
    """
    table = check_q_table(q, "q")
    row_labels = cluster_labels(table, k, method)  # L, Eq. 4.2
    column_labels = cluster_labels(table.T, k, method).T  # C, Eq. 4.3
    return _histograms(row_labels.T, k), _histograms(column_labels, k)  # Eq. 4.4, Eq. 4.5


def intersection(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Eqs. 4.6-4.8: ``out[i, j] = Σ_l min(u[i, l], v[j, l])`` for every pair of rows.

    Args:
        u: ``(n, k)`` histograms.
        v: ``(m, k)`` histograms.

    Returns:
        ``(n, m)``; 1 for identical normalised histograms, 0 for disjoint ones.

    Raises:
        ValueError: On invalid arrays or a different number of columns.
    """
    a = check_q_table(u, "u").astype(np.float64, copy=False)
    b = check_q_table(v, "v").astype(np.float64, copy=False)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"u and v need the same number of bins, not {a.shape[1]} and {b.shape[1]}")
    out = np.zeros((len(a), len(b)))
    for bin_ in range(a.shape[1]):  # one (n, m) slab per bin, never (n, m, k)
        out += np.minimum(a[:, bin_, None], b[None, :, bin_])
    return out


@dataclass(frozen=True, eq=False)
class ValueSimilarity:
    """Chapter 4's similarity between a source and a target Q table, and the Section 4.2 map.

    Arrays are read-only.
    """

    state_score: float
    """``Ī^S``: mean of ``I^S`` (Eq. 4.9)."""
    action_score: float
    """``Ī^A``: mean of ``I^A`` (Eq. 4.9)."""
    action_intersection: np.ndarray
    """``I^A`` (Eq. 4.7), ``(|A_source|, |A_target|)``."""
    source_state_for: np.ndarray
    """``(|S_target|,)``: ``argmax_s I^S[s, s']`` for each target state; ties → lowest ``s``."""
    source_action_for: np.ndarray
    """``(|A_target|,)``: ``argmax_a I^A[a, a']`` for each target action; ties → lowest ``a``."""
    source_shape: tuple[int, int]
    """``(|S|, |A|)`` of the source table."""
    target_shape: tuple[int, int]
    """``(|S'|, |A'|)`` of the target table."""
    k: int
    """Clusters per row and column."""

    def to_dict(self) -> dict[str, float | int | list[int]]:
        """JSON form: the scores, ``k`` and the shapes (not the arrays)."""
        return {
            "state_score": self.state_score,
            "action_score": self.action_score,
            "k": self.k,
            "source_shape": list(self.source_shape),
            "target_shape": list(self.target_shape),
        }


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def state_intersection(
    source_q: np.ndarray, target_q: np.ndarray, k: int = 3, method: Method = "batched"
) -> np.ndarray:
    """The full ``I^S`` (Eq. 4.8), ``(|S|, |S'|)``: for small tables and checks.

    ``value_similarity`` gets its mean and column argmax without building it.

    Args:
        source_q: ``Q ∈ ℝ^{|S|×|A|}``.
        target_q: ``Q' ∈ ℝ^{|S'|×|A'|}``.
        k: Number of clusters.
        method: How ``cluster_labels`` clusters.
    """
    _, source_g = label_histograms(check_q_table(source_q, "source_q"), k, method)
    _, target_g = label_histograms(check_q_table(target_q, "target_q"), k, method)
    return intersection(source_g, target_g)


def value_similarity(
    source_q: np.ndarray, target_q: np.ndarray, k: int = 3, method: Method = "batched"
) -> ValueSimilarity:
    """Section 4.1's scores ``Ī^S``, ``Ī^A`` and the Section 4.2 state and action maps.

    ``I^S`` is never built: a row of G is a histogram of |A| labels, so G has few distinct
    rows. The intersections are computed between the distinct rows of G and G' only; the mean
    weights them by how many states share each row, and the best source state of a target
    state is, among the distinct source rows that reach the column maximum, the lowest state
    index holding one of them (which is what ``np.argmax`` over the full ``I^S`` gives).

    Args:
        source_q: ``Q ∈ ℝ^{|S|×|A|}``, the (completely learned) source.
        target_q: ``Q' ∈ ℝ^{|S'|×|A'|}``, the (partially learned) target.
        k: Number of clusters (the seed: 3).
        method: How ``cluster_labels`` clusters.

    Raises:
        ValueError: On an invalid table, ``k`` or ``method``.
    """
    source = check_q_table(source_q, "source_q")
    target = check_q_table(target_q, "target_q")
    source_f, source_g = label_histograms(source, k, method)
    target_f, target_g = label_histograms(target, k, method)

    action = intersection(source_f, target_f)  # I^A, Eq. 4.7

    rows, first, counts = np.unique(source_g, axis=0, return_index=True, return_counts=True)
    target_rows, target_inverse, target_counts = np.unique(
        target_g, axis=0, return_inverse=True, return_counts=True
    )
    compact = intersection(rows, target_rows)  # I^S (Eq. 4.8) between distinct rows
    n_pairs = len(source_g) * len(target_g)
    state_score = float(counts @ compact @ target_counts) / n_pairs  # Eq. 4.9
    best = np.where(compact == compact.max(axis=0), first[:, None], len(source_g)).min(axis=0)

    return ValueSimilarity(
        state_score=state_score,
        action_score=float(action.mean()),  # Eq. 4.9
        action_intersection=_read_only(action),
        source_state_for=_read_only(best[target_inverse.reshape(-1)].astype(np.intp)),
        source_action_for=_read_only(action.argmax(axis=0).astype(np.intp)),
        source_shape=(int(source.shape[0]), int(source.shape[1])),
        target_shape=(int(target.shape[0]), int(target.shape[1])),
        k=int(k),
    )
