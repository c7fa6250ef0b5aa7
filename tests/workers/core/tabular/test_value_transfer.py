"""Chapter 4's transfer for a discrete target: sampling, similarity, Q copy, training."""

from typing import Any

import numpy as np
import pytest

from workers.core.envs import TaskSpec
from workers.core.similarity.values import ValueSimilarity
from workers.core.tabular import value_transfer as transfer_module
from workers.core.tabular.budget import TabularBudget
from workers.core.tabular.qlearning import (
    CurvePoint,
    QLearner,
    QLearningConfig,
    curve_of,
    learn_from_scratch,
    linear_schedule,
    make_learner,
)
from workers.core.tabular.value_transfer import ValueSource, choose_source, run_value_transfer
from workers.core.transfer.qvalues import transfer_q_values

LAKE = TaskSpec("FrozenLake-v1", {"is_slippery": False})
CAR = TaskSpec("MountainCar-v0", discretize="seed")
BUDGET = TabularBudget("smoke", episodes=400, sampling_episodes=100, eval_every=50, eval_episodes=5)
SEEDS = [0, 1, 2]


@pytest.fixture(scope="module")
def sources() -> list[ValueSource]:
    """An unrelated MountainCar table (learned briefly) and a learned FrozenLake 4x4 one."""
    lake = learn_from_scratch(LAKE, [10], QLearningConfig(episodes=2000, eval_every=1000))
    car = learn_from_scratch(CAR, [10], QLearningConfig(episodes=200, eval_every=200))
    assert lake.curve[0, -1] == 1.0
    return [ValueSource("car", car.q[0]), ValueSource("lake", lake.q[0])]


def test_without_sources_the_run_is_its_scratch_baseline() -> None:
    phases: list[str] = []
    result = run_value_transfer(LAKE, [], BUDGET, SEEDS, on_phase=phases.append)
    try:
        scratch = learn_from_scratch(LAKE, SEEDS, BUDGET.q_learning())
        episodes, curve = curve_of(result.learner)
        np.testing.assert_array_equal(episodes, scratch.episodes)
        np.testing.assert_array_equal(curve, scratch.curve)
        np.testing.assert_array_equal(result.learner.q, scratch.q)
        np.testing.assert_array_equal(result.learner.env_steps, scratch.env_steps)
        assert phases == ["training"]
        assert [(p.name, p.start_episode, p.end_episode) for p in result.phases] == [
            ("training", 0, 400)
        ]
        assert result.chosen == [None] * 3 and result.similarity == [{}, {}, {}]
        assert not result.transferred and result.completed
    finally:
        result.learner.close()


def test_a_frozen_lake_target_chooses_the_frozen_lake_source_by_the_state_score(
    sources: list[ValueSource], monkeypatch: pytest.MonkeyPatch
) -> None:
    learners: list[QLearner] = []

    def keep(*args: Any, **kwargs: Any) -> QLearner:
        learners.append(make_learner(*args, **kwargs))
        return learners[-1]

    monkeypatch.setattr(transfer_module, "make_learner", keep)
    events: list[tuple[str, Any]] = []

    def on_phase(name: str) -> None:
        events.append((name, learners[0].q.copy()))

    def on_eval(point: CurvePoint) -> None:
        events.append(("eval", point.episode))

    result = run_value_transfer(LAKE, sources, BUDGET, SEEDS, on_eval=on_eval, on_phase=on_phase)
    try:
        assert result.learner is learners[0] and result.completed and result.transferred
        assert result.chosen == ["lake"] * 3
        for row in result.similarity:
            assert set(row) == {"car", "lake"}
            assert row["lake"].state_score > row["car"].state_score
            assert row["lake"].target_shape == (16, 4) and row["car"].source_shape == (400, 3)
        names = [name for name, _ in events if name != "eval"]
        assert names == ["sampling", "similarity", "training"]
        evals = [value for name, value in events if name == "eval"]
        assert evals == [0, 50, 100, 150, 200, 250, 300, 350, 400]
        # Sampling evaluates at 0, 50, 100; then the similarity; training evaluates after it.
        order = [name if name != "eval" else value for name, value in events]
        assert order[:5] == ["sampling", 0, 50, 100, "similarity"]
        assert order[5] == "training"
        assert [(p.name, p.start_episode, p.end_episode) for p in result.phases] == [
            ("sampling", 0, 100),
            ("similarity", 100, 100),
            ("training", 100, 400),
        ]
        sampled = dict(events)["similarity"]  # Q after sampling, before the copy
        transferred = dict(events)["training"]  # Q when training starts
        lake = sources[1].q
        for i in range(3):
            expected = transfer_q_values(lake, result.similarity[i]["lake"])
            np.testing.assert_array_equal(transferred[i], expected)
            assert not np.array_equal(transferred[i], sampled[i])
        assert result.learner.episodes_done == 400
    finally:
        result.learner.close()


def test_training_after_a_transfer_follows_the_transfer_schedules(
    sources: list[ValueSource],
) -> None:
    result = run_value_transfer(LAKE, sources, BUDGET, [3])
    try:
        config = BUDGET.q_learning()
        replay = make_learner(LAKE, [3], config)
        lr = linear_schedule(*config.learning_rate, config.episodes)
        eps = linear_schedule(*config.epsilon, config.episodes)
        replay.train(lr[:100], eps[:100])
        replay.q[0] = transfer_q_values(sources[1].q, result.similarity[0]["lake"])
        replay.train(linear_schedule(0.5, 0.01, 300), linear_schedule(0.25, 0.01, 300))
        np.testing.assert_array_equal(replay.q, result.learner.q)
        np.testing.assert_array_equal(curve_of(replay)[1], curve_of(result.learner)[1])
        replay.close()
    finally:
        result.learner.close()


def test_the_action_score_can_choose_the_source_instead(sources: list[ValueSource]) -> None:
    by_state = run_value_transfer(LAKE, sources, BUDGET, SEEDS)
    by_action = run_value_transfer(LAKE, sources, BUDGET, SEEDS, score="action")
    try:
        for i in range(3):
            # the same sampling, hence the same similarities
            for source in ("car", "lake"):
                a, b = by_state.similarity[i][source], by_action.similarity[i][source]
                assert (a.state_score, a.action_score) == (b.state_score, b.action_score)
            assert by_action.chosen[i] == choose_source(by_action.similarity[i], "action")
            assert by_state.chosen[i] == choose_source(by_state.similarity[i], "state")
    finally:
        by_state.learner.close()
        by_action.learner.close()


def _similarity(state: float, action: float) -> ValueSimilarity:
    one = np.zeros(1, np.int64)
    return ValueSimilarity(state, action, np.ones((1, 1)), one, one, (1, 1), (1, 1), 3)


def test_choose_source_by_state_or_action_score() -> None:
    scores = {"a": _similarity(0.9, 0.1), "b": _similarity(0.2, 0.8), "c": _similarity(0.5, 0.5)}
    assert choose_source(scores) == choose_source(scores, "state") == "a"
    assert choose_source(scores, "action") == "b"
    assert choose_source({}) is None
    tied = {"x": _similarity(0.5, 0.5), "y": _similarity(0.5, 0.5)}
    assert choose_source(tied) == "x"  # ties: the earliest


def test_a_bad_score_is_a_value_error(sources: list[ValueSource]) -> None:
    with pytest.raises(ValueError, match="score must be 'state' or 'action'"):
        run_value_transfer(LAKE, sources, BUDGET, SEEDS, score="reward")  # type: ignore[arg-type]


def test_stopping_during_sampling_ends_the_run(sources: list[ValueSource]) -> None:
    points: list[CurvePoint] = []  # yes once the first block of sampling is over
    result = run_value_transfer(
        LAKE, sources, BUDGET, [0], on_eval=points.append, should_stop=lambda: len(points) >= 2
    )
    try:
        assert not result.completed and result.phases == [] and result.chosen == [None]
        assert result.learner.episodes_done == 50
    finally:
        result.learner.close()


def test_without_sampling_the_zero_table_is_compared(sources: list[ValueSource]) -> None:
    budget = TabularBudget(
        "smoke", episodes=200, sampling_episodes=0, eval_every=50, eval_episodes=2
    )
    phases: list[str] = []
    result = run_value_transfer(LAKE, sources, budget, [0], on_phase=phases.append)
    try:
        assert phases == ["similarity", "training"]
        assert [(p.name, p.start_episode, p.end_episode) for p in result.phases] == [
            ("similarity", 0, 0),
            ("training", 0, 200),
        ]
        assert set(result.similarity[0]) == {"car", "lake"}
        assert result.chosen[0] in {"car", "lake"} and result.transferred
    finally:
        result.learner.close()
