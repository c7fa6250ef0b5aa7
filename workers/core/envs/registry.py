"""Finding an env id in Gymnasium's registry, importing the module that registers it.

Gymnasium names a third-party env ``"module:EnvId-v0"``: ``gymnasium.make`` imports
``module`` (which registers ``EnvId-v0``) and builds the env, but ``gymnasium.spec`` does not
import it (Gymnasium 1.x), so a lookup by spec alone fails with "Environment
``module:EnvId`` doesn't exist" for an id that ``make`` would build. :func:`env_spec` imports
the module first, as ``make`` does.

Users bring their own envs as such a module on ``PYTHONPATH``; the CLI and the workers also
import every module listed in ``SIMKNOT_ENV_MODULES`` when they start
(:func:`import_env_modules`), so that the plain ids those modules register work there too.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable, Mapping

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec

ENV_MODULES_VARIABLE = "SIMKNOT_ENV_MODULES"
"""The environment variable that lists env modules (comma-separated)."""


def split_env_id(env_id: str) -> tuple[str | None, str]:
    """``("module", "EnvId-v0")`` for ``"module:EnvId-v0"``; ``(None, env_id)`` without a module."""
    if ":" not in env_id:
        return None, env_id
    module, _, name = env_id.partition(":")
    return module, name


def env_spec(env_id: str) -> EnvSpec:
    """The registry's spec of ``env_id``, importing its ``module:`` prefix first.

    Raises:
        gymnasium.error.Error: an unknown or deprecated id.
        ModuleNotFoundError: the prefix names a module that is not installed.
    """
    module, name = split_env_id(env_id)
    if module is not None:
        importlib.import_module(module)  # registers its envs, as gymnasium.make does
    return gym.spec(name)


def parse_env_modules(value: str | None) -> tuple[str, ...]:
    """The module names of a ``SIMKNOT_ENV_MODULES`` value (comma-separated, blanks ignored)."""
    return tuple(name.strip() for name in (value or "").split(",") if name.strip())


def import_env_modules(modules: Iterable[str]) -> list[str]:
    """Import each of ``modules`` (each registers its envs); returns their names.

    Raises:
        ImportError: a module cannot be imported; the message names it and the variable.
    """
    imported = []
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise ImportError(
                f"{ENV_MODULES_VARIABLE} lists {name!r}, which cannot be imported: {exc}"
            ) from exc
        imported.append(name)
    return imported


def import_env_modules_from_environ(environ: Mapping[str, str]) -> list[str]:
    """:func:`import_env_modules` of ``environ[SIMKNOT_ENV_MODULES]`` (a process's start).

    The CLI, each worker and each child process call this with ``os.environ`` once, at their
    start; the core itself never reads the environment.
    """
    return import_env_modules(parse_env_modules(environ.get(ENV_MODULES_VARIABLE)))
