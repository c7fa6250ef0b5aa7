"""The guard against negative transfer: a null score from permuted rewards, and its rule."""

from types import SimpleNamespace

import pytest

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.transfer import TransferRequest, run_transfer
from workers.core.transfer.guard import decide

TARGET = TaskSpec("InvertedPendulum-v5", reward="dense")


def _row(**scores: float) -> dict:
    return {k: SimpleNamespace(similarity=SimpleNamespace(score=v)) for k, v in scores.items()}


def test_the_guard_fires_when_no_entry_beats_the_null_score() -> None:
    rows = [_row(a=0.6, b=0.8), _row(a=0.7, b=0.9)]  # b: mean 0.85
    beaten = decide(rows, nulls=[0.80, 0.86])  # null mean 0.83
    assert (beaten.fired, beaten.best_entry) == (False, "b")
    assert beaten.best_score == pytest.approx(0.85) and beaten.null_score == pytest.approx(0.83)
    assert decide(rows, nulls=[0.85, 0.86]).fired
    exact = [_row(b=0.75), _row(b=0.875)]  # binary fractions: the mean is exactly 0.8125
    assert decide(exact, nulls=[0.8125]).fired  # a tie is not better than no source


@pytest.mark.slow
def test_a_guarded_transfer_reports_its_decision_and_obeys_it(
    pendulum_kb: KnowledgeBase,
) -> None:
    result = run_transfer(
        TransferRequest(TARGET, pendulum_kb.entries(), "simknot", "smoke", [0, 1], guard=True)
    )
    guard = result.guard
    assert guard is not None and guard.best_entry in {e.id for e in pendulum_kb.entries()}
    assert -1.0 < guard.null_score <= 1.0
    names = [p.name for p in result.phases]
    if guard.fired:
        assert result.chosen == [None, None] and "transfer" not in names
    else:
        assert all(c is not None for c in result.chosen) and "transfer" in names
    assert result.summary()["guard"]["fired"] == guard.fired
    assert len(result.similarity) == 2  # the scores are kept either way


@pytest.mark.slow
def test_without_the_guard_nothing_changes(pendulum_kb: KnowledgeBase) -> None:
    result = run_transfer(TransferRequest(TARGET, pendulum_kb.entries(), "simknot", "smoke", [0]))
    assert result.guard is None and result.chosen[0] is not None
