"""Lockstep evaluation: reproducible episodes per (seed, evaluation, episode), stopping, curves."""

import numpy as np
import pytest

from workers.core import stopping
from workers.core.envs import TaskSpec
from workers.core.sac.curve import LearningCurve
from workers.core.sac.evaluation import LockstepEvaluation, evaluate_if_due
from workers.core.sac.events import EvaluationEvent
from workers.core.stopping import StoppedError

TASK = TaskSpec("InvertedPendulum-v5")


def _push_right(obs: np.ndarray) -> np.ndarray:
    return np.ones((*obs.shape[:2], 1), np.float32)


def _lean_back(obs: np.ndarray) -> np.ndarray:  # a feedback policy: returns depend on the resets
    return np.clip(2.0 * obs[..., 1:2] + 0.5 * obs[..., 3:4], -3.0, 3.0).astype(np.float32)


def test_each_episode_resets_by_seed_evaluation_and_episode() -> None:
    evaluation = LockstepEvaluation(TASK, [0, 1], episodes=2)
    try:
        first, lengths = evaluation.run(_lean_back, 0, 4, None)
        again, _ = evaluation.run(_lean_back, 0, 4, None)
        later, _ = evaluation.run(_lean_back, 1, 4, None)
    finally:
        evaluation.close()
    assert first.shape == lengths.shape == (2, 2)
    assert np.array_equal(first, again)  # the same evaluation number, the same episodes
    assert not np.array_equal(first, later)
    assert np.array_equal(first, lengths - 1.0)  # +1 per step, 0 on the step it falls
    assert len({*first.ravel().tolist()}) > 1  # seeds and episodes reset differently
    other = LockstepEvaluation(TASK, [1], episodes=2)
    try:  # a seed's episodes do not depend on the seeds beside it
        assert np.array_equal(other.run(_lean_back, 0, 4, None)[0], first[1:])
    finally:
        other.close()


def test_a_stop_interrupts_the_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stopping, "POLL_SECONDS", 0.0)  # ask at every step
    asked: list[int] = []
    evaluation = LockstepEvaluation(TASK, [0], episodes=1)
    try:
        assert evaluation.run(_push_right, 0, 4, lambda: asked.append(1) or False)[1][0, 0] == 4
        assert len(asked) >= 3
        with pytest.raises(StoppedError):
            evaluation.run(_lean_back, 0, 4, lambda: True)
    finally:
        evaluation.close()


def test_an_evaluation_is_due_once_per_multiple_and_a_stopped_one_records_nothing() -> None:
    curve, events = LearningCurve(), []
    point = EvaluationEvent(10, np.ones((1, 2)), np.ones((1, 2), np.int64))
    assert evaluate_if_due(curve, 10, 5, lambda: point, events.append)
    assert curve.steps == [10] and events == [point]
    assert evaluate_if_due(curve, 10, 5, pytest.fail, None)  # already on the curve
    assert evaluate_if_due(curve, 12, 5, pytest.fail, None)  # not a multiple
    assert evaluate_if_due(curve, 15, 0, pytest.fail, None)  # never evaluated

    def stopped() -> EvaluationEvent:
        raise StoppedError("stop")

    assert not evaluate_if_due(curve, 15, 5, stopped, events.append)
    assert curve.steps == [10] and len(events) == 1
