"""Chapter 4's value-based similarity: clustering, histograms, intersections and scores."""

import numpy as np
import pytest

from workers.core.similarity import values
from workers.core.similarity.values import (
    ValueSimilarity,
    cluster_labels,
    intersection,
    label_histograms,
    state_intersection,
    value_similarity,
)

# A hand-made 4×3 table (states × actions), k = 3.
#
# Rows (3 entries each, so at most 3 = k distinct values: labelled by rank, no k-means):
#   s0 [1 2 3] → [0 1 2]    s1 [0 5 4] → [0 2 1]    s2 [2 2 9] → [0 0 1]    s3 [7 1 1] → [1 0 0]
# Columns (4 entries):
#   a0 [1 0 3 7]: 4 distinct, u = [0 1 3 7]; start at u[⌊(2i+1)·4/6⌋] = u[0], u[2], u[3] =
#      0, 3, 7; 0→c0, 1→c0 (1 < 2), 3→c1, 7→c2; update 0.5, 3, 7; stable → [0 0 1 2]
#   a1 [2 5 2 1]: 3 distinct (1 < 2 < 5) → ranks [1 2 1 0]
#   a2 [3 4 9 1]: 4 distinct, u = [1 3 4 9]; start 1, 4, 9; 1→c0, 3→c1 (1 < 2), 4→c1, 9→c2;
#      update 1, 3.5, 9; stable → [1 1 2 0]
Q = np.array([[1, 2, 3], [0, 5, 4], [2, 2, 9], [7, 1, 1]], dtype=float)
L = np.array([[0, 1, 2], [0, 2, 1], [0, 0, 1], [1, 0, 0]])
C = np.array([[0, 1, 1], [0, 2, 1], [1, 1, 2], [2, 0, 0]])
# F[a] = label shares down column a of L:  a0 [0 0 0 1], a1 [1 2 0 0], a2 [2 1 1 0].
F = np.array([[3, 1, 0], [2, 1, 1], [1, 2, 1]]) / 4
# G[s] = label shares along row s of C.
G = np.array([[1, 2, 0], [1, 1, 1], [0, 2, 1], [2, 0, 1]]) / 3

# A 3×2 target. Rows have 2 entries: s'0 [0 1] → [0 1], s'1 [3 2] → [1 0], s'2 [5 5] → [0 0]
# (constant: all 0). Columns [0 3 5] and [1 2 5] → ranks [0 1 2] each.
Q2 = np.array([[0, 1], [3, 2], [5, 5]], dtype=float)
L2 = np.array([[0, 1], [1, 0], [0, 0]])
C2 = np.array([[0, 0], [1, 1], [2, 2]])
F2 = np.array([[2, 1, 0], [2, 1, 0]]) / 3  # a'0 [0 1 0], a'1 [1 0 0]
G2 = np.eye(3)  # s'0 [0 0], s'1 [1 1], s'2 [2 2]
# I^A[a, a'] = Σ min(F[a], F2[a']); both rows of F2 are (2/3, 1/3, 0):
#   a0: min(3/4, 2/3) + min(1/4, 1/3) + 0 = 2/3 + 1/4 = 11/12
#   a1: 1/2 + 1/4 = 3/4;   a2: 1/4 + 1/3 = 7/12;   mean = (11 + 9 + 7) / 12 / 3 = 3/4
I_A = np.array([[11, 11], [9, 9], [7, 7]]) / 12
# G2's rows are one-hot, so I^S[s, s'] = G[s, s'] and I^S = G; each row sums to 1 → mean 1/3.
I_S = G
# Column argmax (ties → lowest index): s'0 (1/3 1/3 0 2/3) → s3; s'1 (2/3 1/3 2/3 0) → s0;
# s'2 (0 1/3 1/3 1/3) → s1. Actions: both columns of I_A peak at a0.
STATE_FOR = [3, 0, 1]
ACTION_FOR = [0, 0]


def test_labels_of_the_hand_made_tables() -> None:
    for method in values.METHODS:
        np.testing.assert_array_equal(cluster_labels(Q, method=method), L)
        np.testing.assert_array_equal(cluster_labels(Q.T, method=method).T, C)
        np.testing.assert_array_equal(cluster_labels(Q2, method=method), L2)
        np.testing.assert_array_equal(cluster_labels(Q2.T, method=method).T, C2)


def test_histograms_of_the_hand_made_tables() -> None:
    f, g = label_histograms(Q)
    np.testing.assert_allclose(f, F)
    np.testing.assert_allclose(g, G)
    f2, g2 = label_histograms(Q2)
    np.testing.assert_allclose(f2, F2)
    np.testing.assert_allclose(g2, G2)


def test_intersections_and_scores_of_the_hand_made_pair() -> None:
    np.testing.assert_allclose(intersection(F, F2), I_A)
    np.testing.assert_allclose(intersection(G, G2), I_S)
    np.testing.assert_allclose(state_intersection(Q, Q2), I_S)
    result = value_similarity(Q, Q2)
    assert result.action_score == pytest.approx(3 / 4)
    assert result.state_score == pytest.approx(1 / 3)
    np.testing.assert_allclose(result.action_intersection, I_A)
    np.testing.assert_array_equal(result.source_state_for, STATE_FOR)
    np.testing.assert_array_equal(result.source_action_for, ACTION_FOR)
    assert result.source_shape == (4, 3) and result.target_shape == (3, 2)
    assert result.to_dict() == {
        "state_score": pytest.approx(1 / 3),
        "action_score": pytest.approx(3 / 4),
        "k": 3,
        "source_shape": [4, 3],
        "target_shape": [3, 2],
    }


def test_intersection_of_a_histogram_with_itself_is_one() -> None:
    u = np.array([[0.2, 0.3, 0.5], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(intersection(u, u), [[1.0, 0.2], [0.2, 1.0]])


def test_result_arrays_are_read_only() -> None:
    result = value_similarity(Q, Q2)
    assert isinstance(result, ValueSimilarity)
    with pytest.raises(ValueError, match="read-only"):
        result.source_state_for[0] = 1


def test_labels_follow_centroids_not_cluster_ids() -> None:
    row = np.array([[10.0, -5.0, 0.1, 9.9, -4.9, 0.0]])
    for method in values.METHODS:
        np.testing.assert_array_equal(cluster_labels(row, method=method), [[2, 0, 1, 2, 0, 1]])
    # Cluster ids whose centroids come out unsorted are relabelled by centroid rank.
    ids = np.array([[0, 1, 2, 1, 0]])
    centroids = np.array([[5.0, -1.0, 2.0]])
    np.testing.assert_array_equal(values._sorted_labels(ids, centroids), [[2, 0, 1, 0, 2]])


def test_higher_values_never_get_lower_labels() -> None:
    x = np.random.default_rng(0).normal(size=(200, 9))
    labels = cluster_labels(x)
    order = np.argsort(x, axis=1)
    assert (np.diff(np.take_along_axis(labels, order, axis=1), axis=1) >= 0).all()
    assert (labels.min(axis=1) == 0).all() and (labels.max(axis=1) == 2).all()


def test_an_assignment_tie_goes_to_the_lower_centroid() -> None:
    # Start 0, 2, 7: 1 is 1 away from both 0 and 2 and joins 0's cluster (update 0.5, 2, 7).
    # Had it joined 2's, the clusters {0} {1 2} {7} would have been stable too.
    for method in values.METHODS:
        np.testing.assert_array_equal(
            cluster_labels(np.array([[0.0, 1.0, 2.0, 7.0]]), method=method), [[0, 0, 1, 2]]
        )


def test_an_empty_cluster_keeps_its_centroid() -> None:
    # From -1, 5, 11 nothing is nearest to 5: the middle cluster stays empty at 5.
    labels = values._lloyd_batched(np.array([[-1.0, 0.0, 10.0, 11.0]]), np.array([[-1.0, 5, 11]]))
    np.testing.assert_array_equal(labels, [[0, 0, 2, 2]])


def test_rows_with_at_most_k_distinct_values_are_labelled_by_rank() -> None:
    x = np.array(
        [
            [0.0, 0.0, 0.0, 0.0],  # unvisited state: all 0
            [3.0, -1.0, 3.0, -1.0],  # two distinct values
            [2.0, 1.0, 2.0, 0.5],  # exactly k = 3
        ]
    )
    for method in values.METHODS:
        np.testing.assert_array_equal(
            cluster_labels(x, method=method), [[0, 0, 0, 0], [1, 0, 1, 0], [2, 1, 2, 0]]
        )


def test_rows_shorter_than_k() -> None:
    x = np.array([[1.0, 2.0], [2.0, 1.0], [4.0, 4.0]])
    for method in values.METHODS:
        np.testing.assert_array_equal(cluster_labels(x, method=method), [[0, 1], [1, 0], [0, 0]])
    # One action and k = 3: every row of L is [0], so F = [[1 0 0]]. The column 0..4 starts
    # at 0, 2, 4; ties send 1 and 3 down; update 0.5, 2.5, 4; stable → C = [0 0 1 1 2].
    f, g = label_histograms(np.arange(5.0)[:, None])
    np.testing.assert_allclose(f, [[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(g, np.eye(3)[[0, 0, 1, 1, 2]])


def test_k_one_and_k_larger_than_a_row() -> None:
    x = np.random.default_rng(1).random((6, 5))
    np.testing.assert_array_equal(cluster_labels(x, k=1), np.zeros((6, 5)))
    np.testing.assert_array_equal(cluster_labels(x, k=7), np.argsort(np.argsort(x, axis=1)))
    f, g = label_histograms(x, k=4)
    assert f.shape == (5, 4) and g.shape == (6, 4)
    np.testing.assert_allclose(f.sum(axis=1), 1.0)
    np.testing.assert_allclose(g.sum(axis=1), 1.0)


def _awkward_table(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Continuous values with repeated values, constant rows and constant columns."""
    x = rng.normal(size=shape)
    n, m = shape
    pool = rng.normal(size=(n, 4))
    tied = rng.random(n) < 0.2  # rows drawn from 4 values each
    x[tied] = np.take_along_axis(pool[tied], rng.integers(0, 4, (int(tied.sum()), m)), axis=1)
    x[rng.random(n) < 0.05] = 0.0  # unvisited states
    x[rng.random(n) < 0.05] = 1.5
    if m > 3:
        x[:, 0] = 0.0  # an action never tried
    return x


@pytest.mark.parametrize(
    "shape", [(6400, 3), (640, 20), (16, 4), (64, 4), (500, 6), (400, 3), (7, 50)]
)
def test_batched_equals_sklearn(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    for x in (rng.random(shape), _awkward_table(rng, shape)):
        for table in (x, x.T):
            np.testing.assert_array_equal(
                cluster_labels(table, method="batched"), cluster_labels(table, method="sklearn")
            )


@pytest.mark.parametrize("seed", range(6))
def test_compressed_state_intersection_equals_the_full_matrix(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shapes = rng.integers(1, 40, 4)
    # Few distinct integer values: many tied entries and many repeated histograms.
    source = rng.integers(0, 5, (shapes[0], shapes[1])).astype(float)
    target = rng.integers(0, 5, (shapes[2], shapes[3])).astype(float)
    full = state_intersection(source, target)
    result = value_similarity(source, target)
    assert full.shape == (shapes[0], shapes[2])
    assert result.state_score == pytest.approx(full.mean(), rel=1e-12)
    np.testing.assert_array_equal(result.source_state_for, full.argmax(axis=0))
    f, _ = label_histograms(source)
    f2, _ = label_histograms(target)
    np.testing.assert_array_equal(result.source_action_for, intersection(f, f2).argmax(axis=0))
    assert result.action_score == pytest.approx(intersection(f, f2).mean())


def test_scores_are_symmetric() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(50, 4)), rng.normal(size=(30, 7))
    ab, ba = value_similarity(a, b), value_similarity(b, a)
    assert ab.state_score == pytest.approx(ba.state_score)
    assert ab.action_score == pytest.approx(ba.action_score)
    np.testing.assert_allclose(ab.action_intersection, ba.action_intersection.T)


def test_labels_ignore_positive_affine_maps() -> None:
    x = np.random.default_rng(4).integers(-20, 20, (40, 6)).astype(float)
    np.testing.assert_array_equal(cluster_labels(x), cluster_labels(4.0 * x + 3.0))


@pytest.mark.parametrize("seed", range(3))
def test_noisy_twins_are_more_similar_than_an_unrelated_table(seed: int) -> None:
    rng = np.random.default_rng(seed)
    # Structured like a sparse-reward task: most states worth little, a few worth a lot,
    # and a fixed preference order over actions (four close ones, two clearly better).
    state_value = rng.random(300) ** 4
    advantage = np.array([0.0, 0.1, 0.2, 0.3, 1.5, 3.0])
    base = 5.0 * state_value[:, None] + advantage[None, :]
    twin_a = base + rng.normal(0.0, 0.01, base.shape)
    twin_b = base + rng.normal(0.0, 0.01, base.shape)
    unrelated = rng.random(base.shape) * base.max()
    twins = value_similarity(twin_a, twin_b)
    other = value_similarity(twin_a, unrelated)
    assert twins.state_score > other.state_score + 0.05
    assert twins.action_score > other.action_score + 0.05


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (np.zeros(3), "must be 2-D"),
        (np.zeros((2, 2, 2)), "must be 2-D"),
        (np.zeros((0, 3)), "must not be empty"),
        (np.array([[1.0, np.nan]]), "must be finite"),
        (np.array([[1.0, np.inf]]), "must be finite"),
        (np.array([[True, False]]), "must hold real numbers"),
        (np.array([[1 + 2j, 0j]]), "must hold real numbers"),
        (np.array([["a", "b"]]), "must hold real numbers"),
    ],
)
def test_invalid_tables_are_refused(bad: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        cluster_labels(bad)
    with pytest.raises(ValueError, match=f"source_q {message}"):
        value_similarity(bad, Q)
    with pytest.raises(ValueError, match=f"target_q {message}"):
        value_similarity(Q, bad)


@pytest.mark.parametrize("k", [0, -1, 2.5, True, "3"])
def test_invalid_k_is_refused(k: object) -> None:
    with pytest.raises(ValueError, match="k must be an integer of at least 1"):
        cluster_labels(Q, k=k)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="k must be an integer of at least 1"):
        value_similarity(Q, Q2, k=k)  # type: ignore[arg-type]


def test_invalid_method_and_bins_are_refused() -> None:
    with pytest.raises(ValueError, match="method must be one of"):
        cluster_labels(Q, method="kmeans++")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="same number of bins"):
        intersection(np.ones((2, 3)) / 3, np.ones((2, 4)) / 4)
    with pytest.raises(ValueError, match="u must be 2-D"):
        intersection(np.ones(3), np.ones((2, 3)))
