import math

import gymnasium as gym
import numpy as np
import pytest

from workers.core.envs import TaskSpec, make_env
from workers.core.envs.rewards import (
    DensePendulumReward,
    SparseForwardReward,
    SparseUprightReward,
    dense_pendulum_reward,
    wrap_reward,
)


def _env(env_id, reward):
    env = make_env(TaskSpec(env_id, reward=reward))
    env.reset(seed=0)
    return env


def _set(env, qpos, qvel):
    env.unwrapped.set_state(np.asarray(qpos, dtype=np.float64), np.asarray(qvel, dtype=np.float64))


def test_dense_reward_on_literal_numbers():
    expected = 10 - 0.01 * math.sin(0.1) ** 2 - (math.cos(0.1) - 1) ** 2 - 0.005 * 0.25
    assert dense_pendulum_reward(0.1, 0.5, False) == pytest.approx(expected, abs=1e-12)
    # ≈ 10 - 9.967e-5 - 2.4979e-5 - 0.00125
    assert dense_pendulum_reward(0.1, 0.5, False) == pytest.approx(9.998625, abs=1e-5)
    assert dense_pendulum_reward(0.0, 0.0, False) == 10.0


def test_dense_reward_terminated_has_no_alive_bonus():
    expected = -0.01 * math.sin(0.5) ** 2 - (math.cos(0.5) - 1) ** 2 - 0.005 * 4.0
    assert dense_pendulum_reward(0.5, -2.0, True) == pytest.approx(expected, abs=1e-12)
    assert dense_pendulum_reward(0.5, -2.0, True) < 0
    assert dense_pendulum_reward(0.0, 0.0, True) == 0.0
    # θ = π: sin² = 0, (cos − 1)² = 4
    assert dense_pendulum_reward(math.pi, 0.0, True) == pytest.approx(-4.0, abs=1e-12)


def test_dense_wrapper_on_a_real_step():
    env = _env("InvertedPendulum-v5", "dense")
    try:
        assert isinstance(env, DensePendulumReward)
        _set(env, [0.0, 0.1], [0.0, 0.5])
        obs, reward, terminated, _, info = env.step(np.array([0.0]))
        assert not terminated
        theta, theta_dot = float(obs[1]), float(obs[3])
        assert theta != 0.0 and theta_dot != 0.0
        expected = (
            10 - 0.01 * math.sin(theta) ** 2 - (math.cos(theta) - 1) ** 2 - 0.005 * theta_dot**2
        )
        assert reward == pytest.approx(expected, abs=1e-12)
        assert info["original_reward"] == 1.0
        assert reward != info["original_reward"]
    finally:
        env.close()


def test_dense_wrapper_on_a_terminating_step():
    env = _env("InvertedPendulum-v5", "dense")
    try:
        _set(env, [0.0, 0.3], [0.0, 0.0])
        obs, reward, terminated, _, info = env.step(np.array([0.0]))
        assert terminated
        theta, theta_dot = float(obs[1]), float(obs[3])
        expected = -0.01 * math.sin(theta) ** 2 - (math.cos(theta) - 1) ** 2 - 0.005 * theta_dot**2
        assert reward == pytest.approx(expected, abs=1e-12)
        assert info["original_reward"] == 0.0
    finally:
        env.close()


def test_default_reward_is_the_envs():
    env = _env("InvertedPendulum-v5", "default")
    try:
        _set(env, [0.0, 0.1], [0.0, 0.5])
        _, reward, *_, info = env.step(np.array([0.0]))
        assert reward == 1.0
        assert "original_reward" not in info
    finally:
        env.close()


def test_sparse_inverted_pendulum():
    env = _env("InvertedPendulum-v5", "sparse")
    try:
        assert isinstance(env, SparseUprightReward)
        _set(env, [0.0, 0.05], [0.0, 0.0])
        obs, reward, terminated, _, info = env.step(np.array([0.0]))
        assert abs(obs[1]) <= 0.2
        assert reward == 1.0 and not terminated
        assert info["original_reward"] == 1.0
        _set(env, [0.0, 0.3], [0.0, 0.0])
        obs, reward, terminated, _, info = env.step(np.array([0.0]))
        assert abs(obs[1]) > 0.2
        assert reward == 0.0 and terminated
        assert info["original_reward"] == 0.0
    finally:
        env.close()


@pytest.mark.parametrize(("qpos", "upright"), [([0.0, 1.2, 0.0], False), ([0.0, 0.0, 0.0], True)])
def test_sparse_double_pendulum(qpos, upright):
    env = _env("InvertedDoublePendulum-v5", "sparse")
    try:
        assert isinstance(env, SparseUprightReward)
        _set(env, qpos, [0.0, 0.0, 0.0])
        _, reward, terminated, _, info = env.step(np.array([0.0]))
        tip_height = float(env.unwrapped.data.site_xpos[0][2])
        assert (tip_height > 1) is upright
        assert reward == (1.0 if upright else 0.0)
        assert terminated is (not upright)
        assert "original_reward" in info
    finally:
        env.close()


@pytest.mark.parametrize("env_id", ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Swimmer-v5"])
def test_sparse_locomotion_follows_x_velocity(env_id):
    env = _env(env_id, "sparse")
    env.action_space.seed(0)
    try:
        assert isinstance(env, SparseForwardReward)
        seen = set()
        for _ in range(30):
            _, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert reward == (1.0 if info["x_velocity"] > 0 else 0.0)
            assert isinstance(info["original_reward"], float)
            seen.add(reward)
            if terminated or truncated:
                env.reset()
        assert seen <= {0.0, 1.0}
    finally:
        env.close()


class HalfCheetahEnv(gym.Env):
    """Fake env whose name makes it a locomotion family; reports a chosen x_velocity."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))

    def __init__(self, x_velocity=None):
        self.x_velocity = x_velocity

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        info = {} if self.x_velocity is None else {"x_velocity": self.x_velocity}
        return np.zeros(1, dtype=np.float32), -5.0, False, False, info


@pytest.mark.parametrize(
    ("x_velocity", "expected"), [(0.3, 1.0), (-0.3, 0.0), (0.0, 0.0), (1e-9, 1.0)]
)
def test_sparse_forward_on_a_fake_env(x_velocity, expected):
    env = wrap_reward(HalfCheetahEnv(x_velocity), "sparse")
    assert isinstance(env, SparseForwardReward)
    env.reset()
    _, reward, *_, info = env.step(np.zeros(1))
    assert reward == expected
    assert info["original_reward"] == -5.0


def test_sparse_forward_without_x_velocity_raises():
    env = wrap_reward(HalfCheetahEnv(None), "sparse")
    env.reset()
    with pytest.raises(KeyError, match="x_velocity"):
        env.step(np.zeros(1))
