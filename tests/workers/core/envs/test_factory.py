import json

import numpy as np
import pytest

from workers.core.envs import (
    EnvInfo,
    TaskSpec,
    TaskSpecError,
    describe_env,
    make_env,
    probe_task,
)

MUJOCO = [
    ("HalfCheetah-v5", 17, 6),
    ("Hopper-v5", 11, 3),
    ("InvertedDoublePendulum-v5", 9, 1),
    ("InvertedPendulum-v5", 4, 1),
    ("Swimmer-v5", 8, 2),
    ("Walker2d-v5", 17, 6),
]


@pytest.mark.parametrize(("env_id", "obs_dim", "act_dim"), MUJOCO)
def test_mujoco_shapes_and_bounds(env_id, obs_dim, act_dim):
    env = make_env(TaskSpec(env_id))
    try:
        info = describe_env(env)
        assert info.observation.kind == "box"
        assert info.action.kind == "box"
        assert info.observation.shape == (obs_dim,)
        assert info.action.shape == (act_dim,)
        assert info.observation.is_continuous and info.action.is_continuous
        assert info.observation.dim == obs_dim and info.action.dim == act_dim
        assert np.all(np.isfinite(info.action.low)) and np.all(np.isfinite(info.action.high))
        np.testing.assert_array_equal(info.action.low, env.action_space.low)
        np.testing.assert_array_equal(info.action.high, env.action_space.high)
        assert np.all(np.isinf(info.observation.low)) and np.all(np.isinf(info.observation.high))
        d = info.to_dict()
        assert d["observation_space"]["low"] == [None] * obs_dim
        assert d["observation_space"]["high"] == [None] * obs_dim
        assert d["action_space"]["low"] == [float(v) for v in env.action_space.low]
        assert d["max_episode_steps"] == 1000
        obs, _ = env.reset(seed=0)
        assert obs.shape == (obs_dim,)
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert obs.shape == (obs_dim,)
        assert np.isfinite(float(reward))
        assert isinstance(terminated, bool) and isinstance(truncated, bool)
    finally:
        env.close()


def test_inverted_pendulum_action_bounds_are_plus_minus_three():
    info = probe_task(TaskSpec("InvertedPendulum-v5"))
    assert info.action.low == (-3.0,)
    assert info.action.high == (3.0,)


def test_pendulum_is_continuous():
    info = probe_task(TaskSpec("Pendulum-v1"))
    assert info.observation.kind == "box" and info.observation.shape == (3,)
    assert info.action.kind == "box" and info.action.shape == (1,)
    assert info.action.low == (-2.0,) and info.action.high == (2.0,)
    assert info.observation.high == (1.0, 1.0, 8.0)
    assert info.max_episode_steps == 200


def test_cartpole_has_discrete_action():
    info = probe_task(TaskSpec("CartPole-v1"))
    assert info.observation.kind == "box" and info.observation.shape == (4,)
    assert info.action.kind == "discrete"
    assert info.action.n == 2 and info.action.shape == () and info.action.dim == 1
    assert not info.action.is_continuous
    assert info.to_dict()["action_space"] == {
        "kind": "discrete",
        "shape": [],
        "n": 2,
        "low": None,
        "high": None,
    }
    assert info.max_episode_steps == 500


@pytest.mark.parametrize(
    ("env_id", "kwargs", "n_obs", "n_act"),
    [
        ("FrozenLake-v1", {}, 16, 4),
        ("FrozenLake-v1", {"map_name": "8x8"}, 64, 4),
        ("Taxi-v4", {}, 500, 6),
    ],
)
def test_toy_text_is_discrete(env_id, kwargs, n_obs, n_act):
    env = make_env(TaskSpec(env_id, env_kwargs=kwargs))
    try:
        info = describe_env(env)
        assert info.observation.kind == "discrete" and info.observation.n == n_obs
        assert info.action.kind == "discrete" and info.action.n == n_act
        obs, _ = env.reset(seed=0)
        assert 0 <= int(obs) < n_obs
        obs, *_ = env.step(0)
        assert 0 <= int(obs) < n_obs
    finally:
        env.close()


def test_env_kwargs_reach_the_env():
    env = make_env(TaskSpec("InvertedPendulum-v5", env_kwargs={"reset_noise_scale": 0.0}))
    try:
        obs, _ = env.reset(seed=3)
        np.testing.assert_array_equal(obs, np.zeros(4))
    finally:
        env.close()


def test_unknown_id_is_an_env_id_error():
    with pytest.raises(TaskSpecError) as err:
        make_env(TaskSpec("NoSuchEnv-v0"))
    assert err.value.field == "env_id"
    assert isinstance(err.value, ValueError)


def test_deprecated_version_is_an_env_id_error():
    # Gymnasium 1.4 deprecates Taxi-v3 in favour of Taxi-v4.
    with pytest.raises(TaskSpecError) as err:
        make_env(TaskSpec("Taxi-v3"))
    assert err.value.field == "env_id"
    assert "Taxi-v4" in str(err.value)


def test_missing_module_is_an_env_id_error():
    with pytest.raises(TaskSpecError) as err:
        make_env(TaskSpec("no_such_module_xyz:Foo-v0"))
    assert err.value.field == "env_id"


def test_bad_kwargs_are_an_env_kwargs_error():
    with pytest.raises(TaskSpecError) as err:
        make_env(TaskSpec("InvertedPendulum-v5", env_kwargs={"not_a_kwarg": 1}))
    assert err.value.field == "env_kwargs"


@pytest.mark.parametrize(
    ("env_id", "reward"), [("HalfCheetah-v5", "dense"), ("CartPole-v1", "sparse")]
)
def test_reward_the_env_lacks_is_a_reward_error(env_id, reward):
    with pytest.raises(TaskSpecError) as err:
        make_env(TaskSpec(env_id, reward=reward))
    assert err.value.field == "reward"
    assert str(err.value).startswith("reward: ")


def test_unknown_reward_variant_is_rejected_by_the_spec():
    with pytest.raises(ValueError, match="bogus"):
        TaskSpec("InvertedPendulum-v5", reward="bogus")
    with pytest.raises(ValueError):
        TaskSpec("")


def test_spec_to_dict():
    spec = TaskSpec("FrozenLake-v1", env_kwargs={"map_name": "8x8"}, reward="default")
    assert spec.to_dict() == {
        "env_id": "FrozenLake-v1",
        "env_kwargs": {"map_name": "8x8"},
        "reward": "default",
    }


def test_seed_makes_action_samples_reproducible():
    def samples(seed):
        env = make_env(TaskSpec("HalfCheetah-v5"), seed=seed)
        try:
            return np.stack([env.action_space.sample() for _ in range(5)])
        finally:
            env.close()

    np.testing.assert_array_equal(samples(7), samples(7))
    assert not np.array_equal(samples(7), samples(8))


@pytest.mark.parametrize("env_id", [m[0] for m in MUJOCO] + ["CartPole-v1", "Taxi-v4"])
def test_probe_task_matches_describe_env_and_is_json(env_id):
    spec = TaskSpec(env_id)
    env = make_env(spec)
    try:
        expected = describe_env(env)
    finally:
        env.close()
    info = probe_task(spec)
    assert isinstance(info, EnvInfo)
    assert info == expected
    d = json.loads(json.dumps(info.to_dict(), allow_nan=False))
    assert d == info.to_dict()
    assert set(d) == {"observation_space", "action_space", "max_episode_steps"}
    if env_id.endswith("-v5"):
        assert d["max_episode_steps"] == 1000


def test_max_episode_steps_kwarg_is_reported():
    info = probe_task(TaskSpec("InvertedPendulum-v5", env_kwargs={"max_episode_steps": 30}))
    assert info.max_episode_steps == 30


def test_kwargs_an_env_rejects_with_any_error_are_an_env_kwargs_error():
    with pytest.raises(TaskSpecError) as err:
        make_env(TaskSpec("FrozenLake-v1", {"map_name": "9x9"}))
    assert err.value.field == "env_kwargs"
    assert "9x9" in str(err.value)
