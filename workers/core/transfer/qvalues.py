"""Q-value transfer between discrete tasks through value-based similarity (Section 4.2).

For every target pair ``(s'_i, a'_j) ∈ S' × A'``: the most similar source state
``s = argmax_{s_k ∈ S} I^S_{k,i}``, the most similar source action
``a = argmax_{a_k ∈ A} I^A_{k,j}``, and ``Q'(s'_i, a'_j) ← Q(s, a)`` (Fig. 4.5: with ``s_2``
the best match of ``s'_2`` and ``a_1`` that of ``a'_3``, ``Q'(s'_2, a'_3) ← Q(s_2, a_1)``).
The learner then runs its course from the transferred table.
"""

from __future__ import annotations

import numpy as np

from workers.core.similarity.values import ValueSimilarity, check_q_table


def transfer_q_values(source_q: np.ndarray, similarity: ValueSimilarity) -> np.ndarray:
    """Section 4.2, Fig. 4.5: a target Q table filled with the best-matching source q-values.

    ``Q'(s', a') = Q(source_state_for[s'], source_action_for[a'])`` for every target pair.

    Args:
        source_q: ``Q ∈ ℝ^{|S|×|A|}``, the table ``similarity`` was computed from.
        similarity: ``value_similarity(source_q, target_q)``.

    Returns:
        A new ``(|S'|, |A'|)`` array (the target's shape) with ``source_q``'s float dtype
        (integer tables give float64).

    Raises:
        ValueError: If ``source_q`` is not a valid table of ``similarity.source_shape``.
    """
    table = check_q_table(source_q, "source_q")
    if table.shape != similarity.source_shape:
        raise ValueError(
            f"source_q has shape {table.shape}, the similarity was computed for a source of "
            f"shape {similarity.source_shape}"
        )
    rows, columns = np.ix_(similarity.source_state_for, similarity.source_action_for)
    transferred: np.ndarray = table[rows, columns]
    return transferred
