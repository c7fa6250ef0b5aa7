"""Task environments: a factory from task specs, reward variants, spaces and bounds."""

from workers.core.envs.bounds import Bounds, bounds_from
from workers.core.envs.factory import (
    EnvInfo,
    SpaceInfo,
    TaskSpecError,
    describe_env,
    describe_space,
    is_discrete_task,
    make_env,
    probe_task,
    task_family,
)
from workers.core.envs.spec import REWARD_VARIANTS, RewardVariant, TaskSpec
from workers.core.envs.state import capture_env_state, restore_env_state

__all__ = [
    "REWARD_VARIANTS",
    "Bounds",
    "EnvInfo",
    "RewardVariant",
    "SpaceInfo",
    "TaskSpec",
    "TaskSpecError",
    "bounds_from",
    "capture_env_state",
    "describe_env",
    "describe_space",
    "is_discrete_task",
    "make_env",
    "probe_task",
    "restore_env_state",
    "task_family",
]
