"""Tabular Q-learning: it learns, its schedules, reproducibility, batching, both loops."""

import json
from typing import Any

import numpy as np
import pytest

from workers.core.envs import TaskSpec
from workers.core.tabular.model import tabular_model
from workers.core.tabular.qlearning import (
    CurvePoint,
    QLearningConfig,
    curve_of,
    learn_from_scratch,
    linear_schedule,
    make_learner,
)

LAKE = TaskSpec("FrozenLake-v1", {"is_slippery": False})
SLIPPERY = TaskSpec("FrozenLake-v1")
CARTPOLE = TaskSpec(
    "CartPole-v1",
    discretize={"bins": [1, 1, 4, 3], "low": [-2.4, -3, -0.21, -2], "high": [2.4, 3, 0.21, 2]},
)
SMALL = QLearningConfig(episodes=300, eval_every=100, eval_episodes=3)


def test_q_learning_solves_non_slippery_frozen_lake() -> None:
    config = QLearningConfig(episodes=2000, eval_every=500, eval_episodes=5)
    result = learn_from_scratch(LAKE, [0, 1, 2], config)
    assert result.completed
    assert result.q.shape == (3, 16, 4)
    assert result.episodes.tolist() == [0, 500, 1000, 1500, 2000]
    assert result.curve.shape == (3, 5)
    np.testing.assert_array_equal(result.curve[:, -1], 1.0)
    for q in result.q:  # the greedy path walks from the start to the goal in 6 steps
        s, visited = 0, 0
        while s != 15 and visited < 16:
            row, col = divmod(s, 4)
            a = int(np.argmax(q[s]))  # 0 left, 1 down, 2 right, 3 up
            row, col = row + (a == 1) - (a == 3), col + (a == 2) - (a == 0)
            s, visited = row * 4 + col, visited + 1
        assert s == 15 and visited == 6


def test_linear_schedule_runs_from_start_to_end() -> None:
    values = linear_schedule(0.95, 0.01, 300_000)
    assert len(values) == 300_000
    assert values[0] == 0.95 and values[-1] == 0.01
    assert (np.diff(values) < 0).all()
    np.testing.assert_allclose(linear_schedule(0.5, 0.0, 3), [0.5, 0.25, 0.0])
    assert linear_schedule(0.5, 0.01, 1).tolist() == [0.5]
    assert len(linear_schedule(0.5, 0.01, 0)) == 0


def test_the_default_config_is_the_seeds() -> None:
    config = QLearningConfig()
    assert (config.episodes, config.eval_every, config.eval_episodes) == (300_000, 100, 10)
    assert config.learning_rate == config.epsilon == (0.95, 0.01)
    assert config.transfer_learning_rate == (0.5, 0.01)
    assert config.transfer_epsilon == (0.25, 0.01)


@pytest.mark.parametrize(
    "bad",
    [
        {"episodes": 0},
        {"eval_every": 0},
        {"eval_episodes": -1},
        {"gamma": 1.5},
        {"gamma": -0.1},
        {"learning_rate": (1.5, 0.01)},
        {"epsilon": (0.5, -0.1)},
        {"transfer_learning_rate": (0.5, 2.0)},
        {"transfer_epsilon": (-1.0, 0.0)},
    ],
)
def test_config_validation(bad: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        QLearningConfig(**bad)


def test_config_round_trips_through_json() -> None:
    config = QLearningConfig(episodes=5000, epsilon=(0.9, 0.05), gamma=0.9)
    again = QLearningConfig.from_dict(json.loads(json.dumps(config.to_dict())))
    assert again == config and isinstance(again.epsilon, tuple)
    assert QLearningConfig.from_dict({}) == QLearningConfig()
    with pytest.raises(ValueError, match="unknown Q-learning settings: alpha"):
        QLearningConfig.from_dict({"alpha": 0.1})


@pytest.mark.parametrize("task", [SLIPPERY, CARTPOLE], ids=["kernel", "generic"])
def test_same_seeds_give_bit_identical_runs_and_other_seeds_differ(task: TaskSpec) -> None:
    config = QLearningConfig(episodes=150, eval_every=50, eval_episodes=3)
    first = learn_from_scratch(task, [0, 1], config)
    again = learn_from_scratch(task, [0, 1], config)
    np.testing.assert_array_equal(first.q, again.q)
    np.testing.assert_array_equal(first.curve, again.curve)
    np.testing.assert_array_equal(first.env_steps, again.env_steps)
    other = learn_from_scratch(task, [2, 3], config)
    assert not np.array_equal(first.q, other.q)
    assert not np.array_equal(first.q[0], first.q[1])  # the seeds of one run differ too


@pytest.mark.parametrize("task", [SLIPPERY, CARTPOLE], ids=["kernel", "generic"])
def test_seeds_batched_in_one_learner_equal_each_seed_alone(task: TaskSpec) -> None:
    config = QLearningConfig(episodes=120, eval_every=40, eval_episodes=2)
    together = learn_from_scratch(task, [4, 5, 6], config)
    for i, seed in enumerate([4, 5, 6]):
        alone = learn_from_scratch(task, [seed], config)
        np.testing.assert_array_equal(together.q[i], alone.q[0])
        np.testing.assert_array_equal(together.curve[i], alone.curve[0])
        assert together.env_steps[i] == alone.env_steps[0]


def test_evaluations_every_eval_every_episodes_starting_at_zero() -> None:
    seen: list[CurvePoint] = []
    config = QLearningConfig(episodes=250, eval_every=100, eval_episodes=2)
    result = learn_from_scratch(SLIPPERY, [0, 1], config, on_eval=seen.append)
    assert result.episodes.tolist() == [0, 100, 200, 250]  # and the end of the run
    assert [p.episode for p in seen] == [0, 100, 200, 250]
    assert all(p.returns.shape == (2,) for p in seen)
    np.testing.assert_array_equal(np.stack([p.returns for p in seen], axis=1), result.curve)


def test_phases_keep_the_learners_evaluation_rhythm() -> None:
    learner = make_learner(SLIPPERY, [0], SMALL)
    try:
        lr, eps = linear_schedule(0.9, 0.1, 150), linear_schedule(0.9, 0.1, 150)
        assert learner.train(lr, eps) and learner.train(lr, eps)
        episodes, returns = curve_of(learner)
        assert episodes.tolist() == [0, 100, 150, 200, 300]
        assert returns.shape == (1, 5)
        assert learner.training_returns().shape == (1, 300)
        with pytest.raises(ValueError, match="one learning rate and one"):
            learner.train(lr, eps[:-1])
    finally:
        learner.close()


def test_should_stop_ends_a_run_after_the_current_block() -> None:
    # Yes from the second evaluation on (the end of the first block): a yes inside a block,
    # asked on a timer, would stop the run there instead.
    points: list[CurvePoint] = []
    result = learn_from_scratch(
        SLIPPERY, [0], SMALL, on_eval=points.append, should_stop=lambda: len(points) >= 2
    )
    assert not result.completed
    assert result.episodes.tolist() == [0, 100]


def test_the_generic_loop_runs_a_task_without_a_kernel_model() -> None:
    learner = make_learner(CARTPOLE, [0, 1], SMALL)
    try:
        assert learner.model is None and len(learner._envs) == 2
        assert (learner.n_states, learner.n_actions) == (12, 2)
        episodes = SMALL.episodes
        learner.train(linear_schedule(0.95, 0.01, episodes), linear_schedule(0.95, 0.01, episodes))
        # CartPole pays 1 per step: the training returns count the steps
        np.testing.assert_array_equal(learner.env_steps, learner.training_returns().sum(axis=1))
        assert (learner.env_steps >= episodes).all() and (learner.env_steps <= 500 * episodes).all()
        assert learner.q.any()
        _, returns = curve_of(learner)
        assert returns.shape == (2, 4) and (returns >= 8).all()  # CartPole lasts 8+ steps
    finally:
        learner.close()
    assert learner._envs == []


def test_the_kernel_counts_env_steps() -> None:
    task = TaskSpec("MountainCar-v0", discretize="seed")
    learner = make_learner(task, [0], QLearningConfig(episodes=20, eval_every=10, eval_episodes=1))
    try:
        assert learner.model is not None
        learner.train(linear_schedule(0.95, 0.01, 20), linear_schedule(0.95, 0.01, 20))
        # MountainCar pays -1 per step
        assert learner.env_steps[0] == -learner.training_returns().sum() == 20 * 200
    finally:
        learner.close()


def test_make_learner_rejects_a_continuous_task() -> None:
    with pytest.raises(ValueError, match=r"Pendulum-v1 is not discrete.*'discretize' grid"):
        make_learner(TaskSpec("Pendulum-v1"), [0], SMALL)
    with pytest.raises(ValueError, match="at least one seed"):
        make_learner(LAKE, [], SMALL)


def test_q_init_is_broadcast_to_every_seed() -> None:
    table = np.arange(64, dtype=np.float64).reshape(16, 4)
    learner = make_learner(LAKE, [0, 1, 2], SMALL, q_init=table)
    np.testing.assert_array_equal(learner.q, np.broadcast_to(table, (3, 16, 4)))
    learner.q[0, 0, 0] = -1.0
    assert table[0, 0] == 0.0  # copied, not aliased
    assert (make_learner(LAKE, [0, 1], SMALL, q_init=np.array(0.5)).q == 0.5).all()
    per_seed = np.stack([table, -table])
    np.testing.assert_array_equal(make_learner(LAKE, [0, 1], SMALL, q_init=per_seed).q, per_seed)
    with pytest.raises(ValueError):
        make_learner(LAKE, [0], SMALL, q_init=np.zeros((16, 3)))


def test_the_frozen_lake_tasks_have_kernel_models_and_cartpole_does_not() -> None:
    from workers.core.envs import make_env

    for task, modelled in ((LAKE, True), (SLIPPERY, True), (CARTPOLE, False)):
        env = make_env(task)
        try:
            assert (tabular_model(env) is not None) == modelled
        finally:
            env.close()
