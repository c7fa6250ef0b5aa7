import json

import mujoco
import numpy as np
import pytest

from workers.core.envs import TaskSpec, capture_env_state, make_env, restore_env_state

STEPS = 20


def _actions(env, n, seed):
    env.action_space.seed(seed)
    return [env.action_space.sample() for _ in range(n)]


def _run(env, actions):
    out = []
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        out.append((np.asarray(obs).copy(), float(reward), terminated, truncated))
        if terminated or truncated:
            # An unseeded reset draws from the env's RNG, so it must replay too.
            out.append((np.asarray(env.reset()[0]).copy(), 0.0, False, False))
    return out


def _assert_same(a, b):
    assert len(a) == len(b)
    for (oa, ra, ta, ua), (ob, rb, tb, ub) in zip(a, b, strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb and ta == tb and ua == ub


def _advanced(spec, warmup):
    env = make_env(spec)
    env.reset(seed=1)
    for a in _actions(env, warmup, seed=2):
        *_, terminated, truncated, _ = env.step(a)
        assert not (terminated or truncated)
    return env


CASES = [
    (TaskSpec("InvertedPendulum-v5"), 3),
    (TaskSpec("Hopper-v5"), 5),
    (TaskSpec("Pendulum-v1"), 10),
    (TaskSpec("FrozenLake-v1", env_kwargs={"is_slippery": True}), 0),
]


@pytest.mark.parametrize(("spec", "warmup"), CASES, ids=lambda c: getattr(c, "env_id", c))
@pytest.mark.parametrize("through_json", [False, True])
def test_restore_replays_identically(spec, warmup, through_json):
    a = _advanced(spec, warmup)
    b = make_env(spec)
    try:
        b.reset(seed=99)
        state = capture_env_state(a)
        if through_json:
            state = json.loads(json.dumps(state))
        restore_env_state(b, state)
        actions = _actions(a, STEPS, seed=3)
        _assert_same(_run(a, actions), _run(b, actions))
    finally:
        a.close()
        b.close()


def test_without_restore_the_replay_differs():
    spec = TaskSpec("FrozenLake-v1", env_kwargs={"is_slippery": True})
    a, b = make_env(spec), make_env(spec)
    try:
        a.reset(seed=1)
        b.reset(seed=99)
        # Action 1 (down) from the start: the slip direction is all the env's RNG.
        ra = [a.step(1)[0] for _ in range(STEPS)]
        rb = [b.step(1)[0] for _ in range(STEPS)]
        assert ra != rb
    finally:
        a.close()
        b.close()


def test_frozen_lake_rng_is_restored_mid_episode():
    spec = TaskSpec("FrozenLake-v1", env_kwargs={"is_slippery": True, "map_name": "8x8"})
    a, b = make_env(spec), make_env(spec)
    try:
        a.reset(seed=5)
        a.step(2)
        b.reset(seed=6)
        restore_env_state(b, json.loads(json.dumps(capture_env_state(a))))
        assert b.unwrapped.s == a.unwrapped.s
        assert b.unwrapped.lastaction == a.unwrapped.lastaction
        assert b.unwrapped.np_random.random() == a.unwrapped.np_random.random()
    finally:
        a.close()
        b.close()


def test_captured_state_is_plain_json():
    env = _advanced(TaskSpec("Pendulum-v1"), 4)
    try:
        state = capture_env_state(env)
        text = json.dumps(state)
        assert json.loads(text)["np_random"] == state["np_random"]
        assert state["elapsed_steps"] == [4]
        assert "attributes" in state and "state" in state["attributes"]
    finally:
        env.close()
    env = _advanced(TaskSpec("Hopper-v5"), 2)
    try:
        state = capture_env_state(env)
        json.dumps(state)
        assert "mujoco" in state and "attributes" not in state
        assert state["elapsed_steps"] == [2]
    finally:
        env.close()


@pytest.mark.parametrize("env_id", ["InvertedPendulum-v5", "Pendulum-v1"])
def test_time_limit_counter_is_restored(env_id):
    kwargs = {"max_episode_steps": 20}
    if env_id == "InvertedPendulum-v5":
        kwargs["reset_noise_scale"] = 0.0  # from rest the pole stays within 0.2 rad for 20 steps
    spec = TaskSpec(env_id, env_kwargs=kwargs)
    a = make_env(spec)
    b = make_env(spec)
    try:
        zero = np.zeros(a.action_space.shape, dtype=a.action_space.dtype)
        a.reset(seed=0)
        for _ in range(8):
            a.step(zero)
        b.reset(seed=1)
        restore_env_state(b, json.loads(json.dumps(capture_env_state(a))))

        def steps_to_truncation(env):
            for i in range(1, 40):
                *_, terminated, truncated, _ = env.step(zero)
                assert not terminated
                if truncated:
                    return i
            return None

        assert steps_to_truncation(a) == 12
        assert steps_to_truncation(b) == 12
    finally:
        a.close()
        b.close()


def test_derived_quantities_are_recomputed_on_restore():
    spec = TaskSpec("InvertedDoublePendulum-v5")
    a = _advanced(spec, 3)
    b = make_env(spec)
    try:
        b.reset(seed=42)
        assert not np.array_equal(a.unwrapped.data.site_xpos, b.unwrapped.data.site_xpos)
        restore_env_state(b, capture_env_state(a))
        # After a step, MuJoCo's site_xpos lags qpos by one substep; recompute it on A too.
        mujoco.mj_forward(a.unwrapped.model, a.unwrapped.data)
        np.testing.assert_array_equal(b.unwrapped.data.site_xpos, a.unwrapped.data.site_xpos)
        np.testing.assert_array_equal(b.unwrapped.data.qpos, a.unwrapped.data.qpos)
    finally:
        a.close()
        b.close()
