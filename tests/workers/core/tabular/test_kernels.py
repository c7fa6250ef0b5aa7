"""The compiled kernels against Gymnasium: dynamics step for step, tables, RNG, ε-greedy."""

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from workers.core.envs import TaskSpec, make_env
from workers.core.tabular import kernels
from workers.core.tabular.model import DEFAULT_MAX_STEPS, TabularModel, tabular_model
from workers.core.tabular.qlearning import run_compiled

STEPS = 400


def _model(env: gym.Env[Any, Any]) -> TabularModel:
    model = tabular_model(env)
    assert model is not None
    return model


def _step(model: TabularModel, x: np.ndarray, action: int, rng: np.ndarray) -> tuple[float, bool]:
    reward, terminated = kernels.step(
        model.family, x, action, model.params, model.levels, model.nxt, model.cumulative,
        model.rewards, model.terminals, rng,
    )  # fmt: skip
    return float(reward), bool(terminated)


def _observe(model: TabularModel, x: np.ndarray) -> int:
    obs = np.zeros(6)
    return int(
        kernels.observe(
            model.family, x, obs, model.pairs, model.rest, model.bins, model.low, model.high
        )
    )


def _sync(env: gym.Env[Any, Any], x: np.ndarray) -> None:
    state = np.asarray(env.unwrapped.state, dtype=np.float64)  # type: ignore[attr-defined]
    x[:] = 0.0
    x[: len(state)] = state


@pytest.mark.parametrize(
    ("env_id", "family"),
    [
        ("MountainCar-v0", kernels.MOUNTAIN_CAR),
        ("Pendulum-v1", kernels.PENDULUM),
        ("Acrobot-v1", kernels.ACROBOT),
    ],
)
def test_control_dynamics_equal_gymnasium_step_for_step(env_id: str, family: int) -> None:
    env = make_env(TaskSpec(env_id, discretize="seed"))
    try:
        model = _model(env)
        assert model.family == family
        assert (model.n_states, model.n_actions) == (
            env.observation_space.n,  # type: ignore[attr-defined]
            env.action_space.n,  # type: ignore[attr-defined]
        )
        actions = np.random.default_rng(5).integers(model.n_actions, size=STEPS)
        rng = np.array([1], np.uint64)
        x = np.zeros(4)
        obs, _ = env.reset(seed=11)
        _sync(env, x)
        assert _observe(model, x) == obs
        resets, cells = 0, {int(obs)}
        for t, a in enumerate(actions):
            obs, reward, terminated, truncated, _ = env.step(int(a))
            kernel_reward, kernel_terminated = _step(model, x, int(a), rng)
            expected = np.asarray(env.unwrapped.state, dtype=np.float64)  # type: ignore[attr-defined]
            np.testing.assert_allclose(x[: len(expected)], expected, rtol=0, atol=1e-9)
            assert kernel_reward == pytest.approx(float(reward), abs=1e-9), t
            assert kernel_terminated == terminated, t
            assert _observe(model, x) == obs, t
            cells.add(int(obs))
            if terminated or truncated:
                obs, _ = env.reset()
                _sync(env, x)
                resets += 1
        assert len(cells) > 5  # the walk visited several cells
        if env_id != "Acrobot-v1":  # limits of 200 steps: at least one reset re-synchronised
            assert resets >= 1
    finally:
        env.close()


def test_pendulum_keeps_its_unbounded_angle_and_rewards_use_the_float32_torque() -> None:
    env = make_env(TaskSpec("Pendulum-v1", discretize="seed"))
    try:
        model = _model(env)
        np.testing.assert_allclose(model.levels, np.linspace(-2, 2, 20), atol=1e-6)
        x = np.array([3.1, 7.9, 0.0, 0.0])
        reward, terminated = _step(model, x, 19, np.array([0], np.uint64))
        assert not terminated and x[0] > math.pi  # Gymnasium does not wrap the state
        torque = float(np.float32(2.0))
        cost = (((3.1 + math.pi) % (2 * math.pi)) - math.pi) ** 2 + 0.1 * 7.9**2
        assert reward == pytest.approx(-(cost + 0.001 * torque**2), abs=1e-6)
        assert x[1] == 8.0  # max_speed
    finally:
        env.close()


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("FrozenLake-v1", {"is_slippery": True}),
        ("FrozenLake-v1", {"map_name": "8x8"}),
        ("Taxi-v4", {}),
        ("Taxi-v4", {"is_rainy": True}),
        ("CliffWalking-v1", {}),
    ],
)
def test_the_table_model_is_env_p_with_cumulative_rows_ending_at_one(
    env_id: str, kwargs: dict[str, Any]
) -> None:
    env = make_env(TaskSpec(env_id, kwargs))
    try:
        model = _model(env)
        inner: Any = env.unwrapped
        assert model.family == kernels.TABLE
        limit = env.spec.max_episode_steps  # type: ignore[union-attr]
        assert model.max_steps == (limit or DEFAULT_MAX_STEPS)  # CliffWalking has no limit
        n_states, n_actions = int(inner.observation_space.n), int(inner.action_space.n)
        assert model.cumulative.shape[:2] == (n_states, n_actions)
        np.testing.assert_allclose(model.cumulative[:, :, -1], 1.0, rtol=0, atol=1e-12)
        assert (np.diff(model.cumulative, axis=2) >= 0).all()
        for s in range(n_states):
            for a in range(n_actions):
                row = inner.P[s][a]
                k = len(row)
                np.testing.assert_allclose(
                    model.cumulative[s, a, :k], np.cumsum([p for p, *_ in row]), atol=1e-12
                )
                assert model.nxt[s, a, :k].tolist() == [s2 for _, s2, _, _ in row]
                assert model.rewards[s, a, :k].tolist() == [float(r) for _, _, r, _ in row]
                assert model.terminals[s, a, :k].tolist() == [bool(d) for *_, d in row]
                # Padding repeats the last real outcome
                assert (model.nxt[s, a, k:] == row[-1][1]).all()
                assert (model.terminals[s, a, k:] == bool(row[-1][3])).all()
        isd = np.asarray(inner.initial_state_distrib, dtype=np.float64)
        assert model.isd_cumulative[-1] == 1.0
        np.testing.assert_allclose(model.isd_cumulative, np.cumsum(isd), atol=1e-12)
    finally:
        env.close()


@pytest.mark.parametrize(
    ("env_id", "kwargs"), [("FrozenLake-v1", {"is_slippery": False}), ("Taxi-v4", {})]
)
def test_deterministic_toy_text_steps_equal_gymnasium(env_id: str, kwargs: dict[str, Any]) -> None:
    env = make_env(TaskSpec(env_id, kwargs))
    try:
        model = _model(env)
        inner: Any = env.unwrapped
        rng = np.array([3], np.uint64)
        actions = np.random.default_rng(0).integers(model.n_actions, size=STEPS)
        s, _ = env.reset(seed=4)
        x = np.array([float(s), 0, 0, 0])
        for a in actions:
            s2, reward, terminated, truncated, _ = env.step(int(a))
            kernel_reward, kernel_terminated = _step(model, x, int(a), rng)
            assert _observe(model, x) == s2 == inner.s
            assert (kernel_reward, kernel_terminated) == (float(reward), terminated)
            if terminated or truncated:
                s, _ = env.reset()
                x[0] = s
    finally:
        env.close()


def test_slippery_frozen_lake_outcomes_follow_their_probabilities() -> None:
    env = make_env(TaskSpec("FrozenLake-v1"))
    try:
        model = _model(env)
        rng = np.array([9], np.uint64)
        x = np.zeros(4)
        outcomes = []
        for _ in range(30_000):
            x[0] = 5 + 1  # state 6: not a hole, not on an edge
            _step(model, x, 1, rng)  # down: slips left, goes down or slips right
            outcomes.append(int(x[0]))
        values, counts = np.unique(outcomes, return_counts=True)
        assert values.tolist() == [5, 7, 10]
        np.testing.assert_allclose(counts / counts.sum(), 1 / 3, atol=0.015)
    finally:
        env.close()


def test_resets_draw_from_gymnasium_initial_distributions() -> None:
    rng = np.array([123], np.uint64)
    x = np.zeros(4)
    taxi = make_env(TaskSpec("Taxi-v4"))
    try:
        model = _model(taxi)
        isd = np.asarray(taxi.unwrapped.initial_state_distrib)  # type: ignore[attr-defined]
        starts = set()
        for _ in range(3000):
            kernels.reset(kernels.TABLE, x, model.isd_cumulative, rng)
            starts.add(int(x[0]))
        assert all(isd[s] > 0 for s in starts) and len(starts) > 200  # 300 possible starts
    finally:
        taxi.close()
    none = np.ones(1)
    for _ in range(500):
        kernels.reset(kernels.MOUNTAIN_CAR, x, none, rng)
        assert -0.6 <= x[0] < -0.4 and x[1] == 0.0
        kernels.reset(kernels.PENDULUM, x, none, rng)
        assert -math.pi <= x[0] < math.pi and -1.0 <= x[1] < 1.0
        kernels.reset(kernels.ACROBOT, x, none, rng)
        assert ((x >= -0.1) & (x < 0.1)).all()


def test_uniform_is_reproducible_and_roughly_uniform_in_0_1() -> None:
    first, second = np.array([2024], np.uint64), np.array([2024], np.uint64)
    draws = np.array([kernels.uniform(first) for _ in range(100_000)])
    again = np.array([kernels.uniform(second) for _ in range(100_000)])
    np.testing.assert_array_equal(draws, again)
    assert first[0] == second[0] != 2024  # the state advances
    assert draws.min() >= 0.0 and draws.max() < 1.0
    assert abs(draws.mean() - 0.5) < 0.01
    histogram, _ = np.histogram(draws, bins=10, range=(0, 1))
    np.testing.assert_allclose(histogram / len(draws), 0.1, atol=0.01)
    other = np.array([kernels.uniform(np.array([2025], np.uint64)) for _ in range(10)])
    assert not np.array_equal(other, draws[:10])


def test_choose_greedy_picks_the_argmax() -> None:
    q = np.array([[0.0, 1.0, 3.0, 2.0], [-1.0, -5.0, -0.5, -2.0]])
    rng = np.array([7], np.uint64)
    assert all(kernels.choose(q, 0, 0.0, rng) == 2 for _ in range(100))
    assert all(kernels.choose(q, 1, 0.0, rng) == 2 for _ in range(100))
    assert rng[0] == 7  # a greedy choice without ties draws nothing


def test_choose_breaks_ties_among_the_maxima_only() -> None:
    q = np.array([[1.0, 3.0, 0.0, 3.0, 2.9]])
    rng = np.array([8], np.uint64)
    picks = np.array([kernels.choose(q, 0, 0.0, rng) for _ in range(2000)])
    values, counts = np.unique(picks, return_counts=True)
    assert values.tolist() == [1, 3]
    assert 0.4 < counts[0] / 2000 < 0.6
    zeros = np.zeros((1, 3))
    assert set(int(kernels.choose(zeros, 0, 0.0, rng)) for _ in range(300)) == {0, 1, 2}


def test_choose_explores_with_probability_epsilon() -> None:
    q = np.array([[0.0, 0.0, 1.0, 0.0]])
    rng = np.array([9], np.uint64)
    picks = np.array([kernels.choose(q, 0, 1.0, rng) for _ in range(4000)])
    np.testing.assert_allclose(np.bincount(picks, minlength=4) / 4000, 0.25, atol=0.03)
    half = np.array([kernels.choose(q, 0, 0.5, rng) for _ in range(4000)])
    assert np.mean(half == 2) == pytest.approx(0.5 + 0.5 / 4, abs=0.03)


def test_run_episodes_counts_steps_and_returns() -> None:
    env = make_env(TaskSpec("MountainCar-v0", discretize="seed"))
    try:
        model = _model(env)
        q = np.zeros((model.n_states, model.n_actions))
        returns = np.empty(4)
        none = np.zeros(4)
        steps = run_compiled(
            *model.kernel_args(), q, np.array([1], np.uint64), none, none, 0.99,
            model.max_steps, False, returns,
        )  # fmt: skip
        # -1 per step; random walks from the valley do not reach the flag in 200 steps
        assert steps == -returns.sum() == 4 * 200
        assert not q.any()  # learn=False leaves Q alone
    finally:
        env.close()


def _model_of(spec: TaskSpec) -> TabularModel | None:
    env = make_env(spec)
    try:
        return tabular_model(env)
    finally:
        env.close()


def test_no_model_for_tasks_the_kernels_do_not_step() -> None:
    cartpole_grid = {"bins": [3, 3, 3, 3], "low": [-2.4, -3, -0.21, -3], "high": [2.4, 3, 0.21, 3]}
    assert _model_of(TaskSpec("CartPole-v1", discretize=cartpole_grid)) is None
    assert _model_of(TaskSpec("Pendulum-v1")) is None  # continuous
    car_grid = {"bins": [10, 10], "low": [-1.2, -0.07], "high": [0.6, 0.07], "actions": 3}
    assert _model_of(TaskSpec("MountainCarContinuous-v0", discretize=car_grid)) is None
    # Taxi's fickle passenger changes the destination outside the transition table
    assert _model_of(TaskSpec("Taxi-v4", {"fickle_passenger": True})) is None
    assert _model_of(TaskSpec("Taxi-v4")) is not None


def test_no_model_for_acrobot_with_torque_noise_or_nips_dynamics() -> None:
    # torque_noise_max is a class attribute, not an env_kwargs argument
    with pytest.raises(ValueError, match="env_kwargs"):
        make_env(TaskSpec("Acrobot-v1", {"torque_noise_max": 0.1}, discretize="seed"))
    for attribute, value in (("torque_noise_max", 0.1), ("book_or_nips", "nips")):
        env = make_env(TaskSpec("Acrobot-v1", discretize="seed"))
        try:
            assert tabular_model(env) is not None
            setattr(env.unwrapped, attribute, value)
            assert tabular_model(env) is None
        finally:
            env.close()


def test_no_model_under_a_wrapper_that_changes_rewards() -> None:
    env = gym.wrappers.TransformReward(make_env(TaskSpec("FrozenLake-v1")), lambda r: 2 * float(r))
    try:
        assert tabular_model(env) is None
    finally:
        env.close()
