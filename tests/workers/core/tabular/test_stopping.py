"""Stopping Q-learning between episodes, and the worker's own cap on episode length."""

from __future__ import annotations

import time

import pytest

from tests.workers.core.stop_requests import stop_after
from workers.core import stopping
from workers.core.envs import TaskSpec, make_env
from workers.core.stopping import StoppedError
from workers.core.tabular.model import MAX_EPISODE_STEPS, tabular_model
from workers.core.tabular.qlearning import QLearningConfig, linear_schedule, make_learner

LONG = TaskSpec("Pendulum-v1", env_kwargs={"max_episode_steps": 100_000}, discretize="seed")
"""Discretised Pendulum never terminates: every episode is 100,000 compiled steps."""


def test_a_huge_time_limit_is_capped_for_the_compiled_episodes() -> None:
    spec = TaskSpec("FrozenLake-v1", env_kwargs={"max_episode_steps": 10**12})
    env = make_env(spec)
    try:
        model = tabular_model(env)
    finally:
        env.close()
    assert model is not None and model.max_steps == MAX_EPISODE_STEPS


def test_training_stops_inside_a_block_of_long_episodes() -> None:
    config = QLearningConfig(episodes=200, eval_every=200, eval_episodes=1)
    learner = make_learner(LONG, [0], config)
    try:
        learner.evaluate()  # compiled and warm: what follows is the block alone
        event, when = stop_after(0.5)
        completed = learner.train(
            linear_schedule(0.5, 0.01, 200), linear_schedule(0.5, 0.01, 200), None, event.is_set
        )
        latency = time.monotonic() - when[0]
    finally:
        learner.close()
    assert not completed and learner.episodes_done == 0  # 200 episodes would take ~10 s
    assert latency < stopping.POLL_SECONDS + 1.5, latency


def test_an_evaluation_stops_between_its_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stopping, "POLL_SECONDS", 0.0)
    learner = make_learner(LONG, [0], QLearningConfig(eval_episodes=50))
    calls = [0]

    def third_time() -> bool:
        calls[0] += 1
        return calls[0] >= 3

    try:
        with pytest.raises(StoppedError):
            learner.evaluate(should_stop=third_time)
    finally:
        learner.close()
    assert calls[0] == 3 and learner.curve == []
