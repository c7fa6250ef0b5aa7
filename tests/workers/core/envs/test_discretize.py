"""Discretised tasks: the seed's grids (Table 4.1), explicit grids, cell indexing, errors."""

import json
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from workers.core.envs import TaskSpec, TaskSpecError, make_env
from workers.core.envs.discretize import (
    SEED_GRIDS,
    DiscretizeAction,
    DiscretizeObservation,
    Grid,
    grid_for,
    tabular_grid,
)

CARTPOLE_GRID: dict[str, Any] = {
    "bins": [3, 3, 3, 3],
    "low": [-2.4, -3.0, -0.21, -3.0],
    "high": [2.4, 3.0, 0.21, 3.0],
}


@pytest.mark.parametrize(
    ("env_id", "n_states", "n_actions"),
    [("Acrobot-v1", 6400, 3), ("MountainCar-v0", 400, 3), ("Pendulum-v1", 640, 20)],
)
def test_the_seed_grids_have_table_4_1_sizes(env_id: str, n_states: int, n_actions: int) -> None:
    env = make_env(TaskSpec(env_id, discretize="seed"), seed=0)
    try:
        assert isinstance(env.observation_space, gym.spaces.Discrete)
        assert isinstance(env.action_space, gym.spaces.Discrete)
        assert (env.observation_space.n, env.action_space.n) == (n_states, n_actions)
        grid = tabular_grid(env)
        assert grid is SEED_GRIDS[type(env.unwrapped).__name__]
        assert grid.n_states == n_states
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        for _ in range(50):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs) and math.isfinite(float(reward))
            if terminated or truncated:
                obs, _ = env.reset()
    finally:
        env.close()


def test_an_explicit_grid_on_cartpole_has_81_states_and_keeps_its_actions() -> None:
    env = make_env(TaskSpec("CartPole-v1", discretize=CARTPOLE_GRID))
    try:
        assert env.observation_space == gym.spaces.Discrete(81)
        assert env.action_space == gym.spaces.Discrete(2)  # already discrete: not wrapped
        assert isinstance(env, DiscretizeObservation)
        assert not isinstance(env, DiscretizeAction)
        grid = tabular_grid(env)
        assert grid is not None and grid.bins == (3, 3, 3, 3) and grid.angle_pairs == ()
        obs, _ = env.reset(seed=1)
        raw = np.asarray(env.unwrapped.state, dtype=np.float32)  # type: ignore[attr-defined]
        assert obs == grid.index(raw)
        assert 0 <= obs < 81
    finally:
        env.close()


def test_a_plain_env_has_no_grid() -> None:
    env = make_env(TaskSpec("CartPole-v1"))
    try:
        assert tabular_grid(env) is None
    finally:
        env.close()


def test_cells_are_indexed_row_major_with_edges_and_outliers_in_the_edge_cells() -> None:
    grid = Grid(bins=(2, 3), low=(0.0, 0.0), high=(1.0, 3.0))
    assert grid.n_states == 6
    points = {
        (0.0, 0.0): 0,  # the low corner
        (0.25, 0.5): 0,
        (0.25, 1.0): 1,  # a cell's low edge belongs to it
        (0.25, 2.5): 2,
        (0.75, 0.5): 3,  # row-major: the first variable is the slow one
        (0.5, 1.0): 4,
        (1.0, 3.0): 5,  # the high edges fall in the last cells
        (-5.0, -1.0): 0,  # below the range: the first cells
        (7.0, 10.0): 5,  # above it: the last ones
        (-5.0, 10.0): 2,
        (7.0, -1.0): 3,
    }
    for point, cell in points.items():
        assert grid.index(np.array(point)) == cell, point
    batch = np.array(list(points)).reshape(11, 1, 2)
    np.testing.assert_array_equal(grid.index(batch), np.array(list(points.values()))[:, None])
    # The same as numpy's C-order flattening of the cell coordinates
    assert np.ravel_multi_index((1, 2), (2, 3)) == 5


def test_angle_pairs_are_read_with_atan2_and_come_first() -> None:
    grid = Grid(bins=(4, 2), low=(-math.pi, 0.0), high=(math.pi, 1.0), angle_pairs=((1, 2),))
    for theta, x, expected in [
        (-3.0, 0.2, (0, 0)),
        (-1.0, 0.7, (1, 1)),
        (0.5, 0.2, (2, 0)),
        (2.5, 0.9, (3, 1)),
        (math.pi, 0.9, (3, 1)),
    ]:
        obs = np.array([x, math.cos(theta), math.sin(theta)])
        features = grid.features(obs)
        np.testing.assert_allclose(features, [math.atan2(obs[2], obs[1]), x])
        assert grid.index(obs) == expected[0] * 2 + expected[1]


def test_the_pendulum_seed_grid_reads_theta_from_cos_and_sin() -> None:
    grid = SEED_GRIDS["PendulumEnv"]
    theta, thdot = 1.0, -3.0
    obs = np.array([math.cos(theta), math.sin(theta), thdot], dtype=np.float32)
    cell_theta = math.floor((theta + math.pi) / (2 * math.pi) * 32)
    cell_thdot = math.floor((thdot + 8.0) / 16.0 * 20)
    assert grid.index(obs) == cell_theta * 20 + cell_thdot


def test_pendulum_action_levels_are_linspace_minus_2_to_2() -> None:
    env = make_env(TaskSpec("Pendulum-v1", discretize="seed"))
    try:
        assert isinstance(env, DiscretizeAction)
        assert env.levels.shape == (20, 1) and env.levels.dtype == np.float32  # the Box's dtype
        np.testing.assert_allclose(env.levels[:, 0], np.linspace(-2.0, 2.0, 20), atol=1e-6)
        np.testing.assert_array_equal(env.action(0), [-2.0])
        np.testing.assert_array_equal(env.action(19), [2.0])
        np.testing.assert_allclose(env.action(np.int64(10)), [-2.0 + 10 * 4.0 / 19], rtol=1e-6)
    finally:
        env.close()


def test_an_explicit_grid_with_action_levels_discretises_a_box_action() -> None:
    grid = {"bins": [4, 4, 5], "low": [-1, -1, -8], "high": [1, 1, 8], "actions": 5}
    env = make_env(TaskSpec("Pendulum-v1", discretize=grid))
    try:
        assert (env.observation_space.n, env.action_space.n) == (80, 5)  # type: ignore[attr-defined]
        assert isinstance(env, DiscretizeAction)
        np.testing.assert_allclose(env.levels[:, 0], [-2, -1, 0, 1, 2])
    finally:
        env.close()


def _discretize_error(env_id: str, discretize: Any) -> TaskSpecError:
    with pytest.raises(TaskSpecError) as caught:
        make_env(TaskSpec(env_id, discretize=discretize))
    assert caught.value.field == "discretize"
    assert str(caught.value).startswith("discretize: ")
    return caught.value


def test_seed_is_only_for_the_three_control_tasks() -> None:
    error = _discretize_error("CartPole-v1", "seed")
    assert "CartPoleEnv" in error.message and "Acrobot-v1" in error.message


def test_an_unknown_preset_is_rejected() -> None:
    assert "'seed'" in _discretize_error("Acrobot-v1", "paper").message


def test_a_grid_needs_one_entry_per_observation_variable() -> None:
    grid = {"bins": [3, 3], "low": [-1, -1], "high": [1, 1]}
    assert "observes 4" in _discretize_error("CartPole-v1", grid).message


def test_a_grid_with_unknown_or_missing_keys_is_rejected() -> None:
    assert "extra" in _discretize_error("CartPole-v1", {**CARTPOLE_GRID, "extra": 1}).message
    _discretize_error("CartPole-v1", {"bins": [3, 3, 3, 3], "low": [0, 0, 0, 0]})


def test_a_continuous_action_space_needs_actions() -> None:
    grid = {"bins": [4, 4, 5], "low": [-1, -1, -8], "high": [1, 1, 8]}
    assert "actions" in _discretize_error("Pendulum-v1", grid).message


@pytest.mark.parametrize(
    "grid",
    [
        {"bins": [3, 3, 3, 0], "low": [0] * 4, "high": [1] * 4},  # a variable without bins
        {"bins": [3] * 4, "low": [0, 0, 1, 0], "high": [1] * 4},  # low == high
        {"bins": [3] * 4, "low": [0] * 4, "high": [1, 1, 1, math.inf]},  # infinite range
        {"bins": [3] * 4, "low": [0, 0, 0], "high": [1, 1, 1]},  # ragged
        {"bins": 3, "low": [0] * 4, "high": [1] * 4},  # not a list (TypeError inside)
    ],
)
def test_bad_grids_are_task_spec_errors(grid: dict[str, Any]) -> None:
    _discretize_error("CartPole-v1", grid)


def test_a_pendulum_grid_with_one_action_level_is_rejected() -> None:
    grid = {"bins": [4, 4, 5], "low": [-1, -1, -8], "high": [1, 1, 8], "actions": 1}
    assert "2 levels" in _discretize_error("Pendulum-v1", grid).message


def test_a_discrete_observation_space_cannot_be_discretised() -> None:
    _discretize_error("FrozenLake-v1", {"bins": [4], "low": [0], "high": [16]})


def test_grid_for_reads_the_unwrapped_family() -> None:
    env = gym.make("MountainCar-v0")
    try:
        assert grid_for("seed", env) is SEED_GRIDS["MountainCarEnv"]
    finally:
        env.close()


@pytest.mark.parametrize("discretize", ["seed", CARTPOLE_GRID])
def test_the_discretize_field_round_trips_through_json(discretize: Any) -> None:
    spec = TaskSpec("CartPole-v1", {"max_episode_steps": 100}, discretize=discretize)
    recorded = spec.to_dict()
    assert recorded["discretize"] == discretize
    again = TaskSpec.from_dict(json.loads(json.dumps(recorded)))
    assert again == spec and again.discretize == discretize


def test_no_discretize_is_not_recorded() -> None:
    spec = TaskSpec("FrozenLake-v1")
    assert "discretize" not in spec.to_dict()
    assert TaskSpec.from_dict(spec.to_dict()).discretize is None


def test_discretize_must_be_a_string_or_an_object() -> None:
    with pytest.raises(ValueError, match="discretize"):
        TaskSpec("CartPole-v1", discretize=[3, 3])  # type: ignore[arg-type]
