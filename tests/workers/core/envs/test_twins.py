"""Twins: each one is its stock task through exactly the transform it reports."""

import gymnasium as gym
import numpy as np
import pytest

from workers.core.envs import TaskSpec, make_env, task_family
from workers.core.envs.twins import (
    VARIANTS,
    make_transform,
    register_twins,
    twin_of,
    twin_transform,
)

TWINS = "workers.core.envs.twins"


@pytest.mark.parametrize("variant", VARIANTS)
def test_a_twin_steps_as_its_stock_task_through_its_transform(variant: str) -> None:
    env_id = f"{TWINS}:InvertedPendulum-{variant}-v0"
    twin, stock = make_env(TaskSpec(env_id), seed=0), gym.make("InvertedPendulum-v5")
    transform = twin_transform(env_id)
    y, _ = twin.reset(seed=5)
    x, _ = stock.reset(seed=5)
    np.testing.assert_allclose(transform.source_obs(y[None])[0], x, atol=1e-12)
    for _ in range(30):
        a_y = twin.action_space.sample()
        y, r_y, term_y, *_ = twin.step(a_y)
        a_x = transform.source_actions(a_y[None])[0].astype(np.float32)
        x, r_x, term_x, *_ = stock.step(a_x)
        np.testing.assert_allclose(transform.source_obs(y[None])[0], x, atol=1e-9)
        assert r_y == r_x and term_y == term_x
        if term_x:
            break
    assert task_family(TaskSpec(env_id)) == "InvertedPendulumEnv"
    twin.close()
    stock.close()


def test_the_transforms_are_what_their_names_say() -> None:
    shuffled = make_transform("HalfCheetah", "shuffled", 17, 6)
    assert np.all(np.count_nonzero(shuffled.obs_matrix, axis=1) == 1)
    assert not np.allclose(np.abs(shuffled.obs_matrix), np.eye(17))  # reordered
    assert np.any(shuffled.obs_matrix < 0) and not np.allclose(
        np.abs(shuffled.obs_matrix).sum(1), 1
    )
    padded = make_transform("Hopper", "padded", 11, 3)
    assert padded.obs_matrix.shape == (16, 11) and padded.extra_obs == 5
    duplicated = make_transform("Hopper", "duplicated", 11, 3)
    assert duplicated.action_matrix.shape == (3, 4)
    a_x = np.array([[0.3, -0.2, 0.9]])
    np.testing.assert_allclose(duplicated.source_actions(duplicated.twin_actions(a_x)), a_x)
    again = make_transform("HalfCheetah", "shuffled", 17, 6)
    np.testing.assert_array_equal(again.obs_matrix, shuffled.obs_matrix)  # fixed, not drawn
    with pytest.raises(ValueError, match="unknown twin variant"):
        make_transform("Hopper", "mirrored", 11, 3)


def test_padded_noise_is_irrelevant_and_seeded() -> None:
    env_id = f"{TWINS}:InvertedPendulum-padded-v0"
    first, second = make_env(TaskSpec(env_id)), make_env(TaskSpec(env_id))
    y1, _ = first.reset(seed=3)
    y2, _ = second.reset(seed=3)
    np.testing.assert_array_equal(y1, y2)
    assert y1.shape == (6,) and np.any(y1[4:] != 0)


def test_twin_ids() -> None:
    assert len(register_twins()) == 4 * len(VARIANTS)  # idempotent
    assert twin_of(f"{TWINS}:Hopper-padded-v0") == ("Hopper-v5", "padded")
    assert twin_of("Hopper-padded-v0") == ("Hopper-v5", "padded")
    assert twin_of("Hopper-v5") is None
    with pytest.raises(ValueError, match="not a twin"):
        twin_transform("Hopper-v5")
