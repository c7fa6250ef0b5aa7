"""Section 4.2's q-value transfer through the value-based state and action maps."""

import numpy as np
import pytest

from workers.core.similarity.values import value_similarity
from workers.core.transfer.qvalues import transfer_q_values

# Every row of F and of G of this table differs from the others (see test_values.py), so a
# relabelled copy of it matches each of its states and actions to exactly one source one.
SOURCE = np.array([[1, 2, 3], [0, 5, 4], [2, 2, 9], [7, 1, 1]], dtype=float)


def test_fig_4_5_target_pair_takes_its_best_source_pair() -> None:
    # Target state s'_i is source state STATES[i] and target action a'_j is ACTIONS[j], with
    # the values rescaled (k-means labels do not change under a positive affine map). In
    # Fig. 4.5's 1-based names: s'_2 ↔ s_2 and a'_3 ↔ a_1.
    states, actions = np.array([2, 1, 3, 0]), np.array([1, 2, 0])
    target = 10.0 * SOURCE[np.ix_(states, actions)] - 3.0
    similarity = value_similarity(SOURCE, target)
    np.testing.assert_array_equal(similarity.source_state_for, states)
    np.testing.assert_array_equal(similarity.source_action_for, actions)
    transferred = transfer_q_values(SOURCE, similarity)
    assert transferred[1, 2] == SOURCE[1, 0]  # Q'(s'_2, a'_3) ← Q(s_2, a_1)
    np.testing.assert_array_equal(transferred, SOURCE[np.ix_(states, actions)])


def test_each_target_pair_copies_the_mapped_source_pair() -> None:
    target = np.array([[0, 1], [3, 2], [5, 5]], dtype=float)
    similarity = value_similarity(SOURCE, target)
    transferred = transfer_q_values(SOURCE, similarity)
    # Mapped states 3, 0, 1 and both actions to a0 (worked out in test_values.py).
    np.testing.assert_array_equal(transferred, [[7, 7], [1, 1], [0, 0]])
    for s in range(3):
        for a in range(2):
            expected = SOURCE[similarity.source_state_for[s], similarity.source_action_for[a]]
            assert transferred[s, a] == expected


@pytest.mark.parametrize(
    ("source_shape", "target_shape"),
    [
        ((16, 4), (64, 4)),
        ((64, 4), (16, 4)),
        ((500, 6), (400, 3)),
        ((7, 2), (3, 20)),
        ((1, 1), (5, 3)),
    ],
)
def test_the_result_has_the_target_shape(
    source_shape: tuple[int, int], target_shape: tuple[int, int]
) -> None:
    rng = np.random.default_rng(sum(source_shape) + sum(target_shape))
    source = rng.normal(size=source_shape).astype(np.float32)
    target = rng.normal(size=target_shape)
    transferred = transfer_q_values(source, value_similarity(source, target))
    assert transferred.shape == target_shape
    assert transferred.dtype == np.float32
    assert np.isin(transferred, source).all()


def test_the_source_table_is_not_modified() -> None:
    source = SOURCE.copy()
    transferred = transfer_q_values(source, value_similarity(source, SOURCE[:2]))
    transferred[:] = -1.0
    np.testing.assert_array_equal(source, SOURCE)


def test_a_source_of_another_shape_is_refused() -> None:
    similarity = value_similarity(SOURCE, SOURCE)
    with pytest.raises(ValueError, match=r"source_q has shape \(3, 3\)"):
        transfer_q_values(SOURCE[:3], similarity)
    with pytest.raises(ValueError, match="source_q must be finite"):
        transfer_q_values(np.full((4, 3), np.nan), similarity)
