import pytest

from workers.core.envs import TaskSpec
from workers.core.sac import SACConfig


@pytest.fixture
def pendulum() -> TaskSpec:
    return TaskSpec("InvertedPendulum-v5")


@pytest.fixture
def small_config() -> SACConfig:
    """Table A.3 with evaluation on a short grid and fewer episodes, for fast tests."""
    return SACConfig(eval_every=100, eval_episodes=2, learning_starts=50, rng_pool_updates=32)
