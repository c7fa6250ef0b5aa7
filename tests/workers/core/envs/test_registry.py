"""Third-party env modules: ``module:Id`` ids and ``SIMKNOT_ENV_MODULES`` (a real module)."""

import sys
import uuid
from pathlib import Path

import gymnasium as gym
import pytest

from workers.core.envs import TaskSpec, TaskSpecError, make_env
from workers.core.envs.registry import (
    env_spec,
    import_env_modules,
    import_env_modules_from_environ,
    parse_env_modules,
    split_env_id,
)

MODULE_TEXT = """
import gymnasium as gym
from gymnasium.envs.classic_control.pendulum import PendulumEnv

gym.register("{name}-v0", entry_point=PendulumEnv, max_episode_steps=40)
"""


def write_env_module(directory: Path) -> tuple[str, str]:
    """A module on disk that registers a pendulum under a fresh id: (module, env name)."""
    suffix = uuid.uuid4().hex[:8]
    module, name = f"user_envs_{suffix}", f"UserPendulum{suffix}"
    (directory / f"{module}.py").write_text(MODULE_TEXT.format(name=name))
    return module, name


@pytest.fixture
def user_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[str, str]:
    monkeypatch.syspath_prepend(str(tmp_path))
    module, name = write_env_module(tmp_path)
    yield module, name
    sys.modules.pop(module, None)
    gym.registry.pop(f"{name}-v0", None)


def test_split_env_id() -> None:
    assert split_env_id("pkg.mod:Env-v0") == ("pkg.mod", "Env-v0")
    assert split_env_id("Hopper-v5") == (None, "Hopper-v5")


def test_gymnasium_spec_alone_does_not_import_the_module(user_module) -> None:
    module, name = user_module
    with pytest.raises(gym.error.Error):
        gym.spec(f"{module}:{name}-v0")  # the bug this module works around


def test_env_spec_imports_the_module_and_make_env_builds_it(user_module) -> None:
    module, name = user_module
    assert env_spec(f"{module}:{name}-v0").id == f"{name}-v0"
    env = make_env(TaskSpec(f"{module}:{name}-v0"), seed=0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3,) and env.spec is not None and env.spec.max_episode_steps == 40
    env.close()


def test_a_module_that_is_not_installed_is_a_clear_task_spec_error() -> None:
    with pytest.raises(TaskSpecError, match="cannot import the module") as caught:
        make_env(TaskSpec("no_such_module_here:Env-v0"))
    assert caught.value.field == "env_id"


def test_env_modules_from_the_environment_register_plain_ids(user_module) -> None:
    module, name = user_module
    assert parse_env_modules(f" {module} , ,") == (module,)
    assert import_env_modules_from_environ({"SIMKNOT_ENV_MODULES": module}) == [module]
    assert make_env(TaskSpec(f"{name}-v0")).observation_space.shape == (3,)
    assert import_env_modules_from_environ({}) == []


def test_an_env_module_that_cannot_be_imported_names_the_variable() -> None:
    with pytest.raises(ImportError, match="SIMKNOT_ENV_MODULES lists 'absent_mod_x'"):
        import_env_modules(["absent_mod_x"])
