"""Training-episode bookkeeping: returns and lengths add up; an ended one is recorded, reset."""

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from workers.core.sac.episodes import record_step
from workers.core.sac.events import EpisodeEvent


@dataclass
class _State:
    envs: list[Any]
    seeds: list[int]
    obs: np.ndarray
    episode_returns: np.ndarray = field(default_factory=lambda: np.zeros(2))
    episode_lengths: np.ndarray = field(default_factory=lambda: np.zeros(2, np.int64))
    episodes: list[list[tuple[int, float, int]]] = field(default_factory=lambda: [[], []])
    num_steps: int = 0


def test_an_ended_episode_is_recorded_reported_and_its_env_reset() -> None:
    envs = [gym.make("InvertedPendulum-v5") for _ in range(2)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    state, events = _State(envs, [7, 8], np.full((2, 4), 9.0, np.float32)), []
    state.num_steps = 1
    record_step(state, np.array([1.0, 2.0]), np.array([False, False]), events.append)
    state.num_steps = 2
    record_step(state, np.array([0.5, 1.0]), np.array([False, True]), events.append)
    assert state.episodes == [[], [(2, 3.0, 2)]]
    assert events == [EpisodeEvent(1, 8, 2, 3.0, 2)]
    assert state.episode_returns.tolist() == [1.5, 0.0] and state.episode_lengths.tolist() == [2, 0]
    assert np.all(state.obs[0] == 9.0) and np.all(np.abs(state.obs[1]) < 0.1)  # a fresh reset
    record_step(state, np.array([1.0, 1.0]), np.array([True, False]), None)  # no callback
    assert state.episodes[0] == [(2, 2.5, 3)]
    for env in envs:
        env.close()
