"""Checks of a task's env id and kwargs that build no environment and import nothing.

Plain ids are looked up in Gymnasium's registry, which names entry points as strings, so no
env module is imported. ``module:Id`` ids would need their module imported to register; the
service imports nothing a request names, so such ids are refused unless the operator lists
the module in ``SIMKNOT_ENV_MODULES`` (its top-level package must then be installed; the id is
left to the probe job a worker runs).

Kwargs are checked against ``service/env_kwargs.json``, the constructor parameters of each
registered env (written by ``python -m workers.core.envs.catalog``): unknown names, rendering
and file-path parameters, and values of the wrong JSON type are 422s. ``max_episode_steps``
(a ``gymnasium.make`` argument) is accepted for every env, up to ``MAX_EPISODE_STEPS``.
"""

from __future__ import annotations

import functools
import importlib.machinery
import json
import re
from importlib import resources
from typing import Any, Final

import gymnasium
from gymnasium.envs.registration import EnvSpec

from service.errors import InvalidInput

MAX_EPISODE_STEPS: Final = 100_000
"""The longest episode a task may ask for (the seed's MuJoCo tasks use 1,000)."""
MAKE_ONLY_KWARGS: Final[frozenset[str]] = frozenset(
    {"disable_env_checker", "apply_api_compatibility", "autoreset", "render_mode"}
)
"""``gymnasium.make`` arguments a task may not set (workers choose them)."""
INTEGER_RANGES: Final[dict[str, tuple[int, int]]] = {"frame_skip": (1, 100)}
"""Integer parameters whose size is the cost of one env step."""
_MODULE = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")
_ENV_NAME = re.compile(r"^(?:[\w.-]+/)?[\w.-]+-v\d+$")


@functools.cache
def catalog() -> dict[str, dict[str, dict[str, Any]]]:
    """Env id → parameter name → ``{"kinds": [...], "default": ...}`` (read once)."""
    text = resources.files("service").joinpath("env_kwargs.json").read_text()
    envs: dict[str, dict[str, dict[str, Any]]] = json.loads(text)["envs"]
    return envs


def _allowed_module(module: str, allowed: frozenset[str]) -> bool:
    return any(module == name or module.startswith(name + ".") for name in allowed)


def check_env_id(env_id: str, env_modules: frozenset[str] = frozenset()) -> EnvSpec | None:
    """The registry's spec for ``env_id`` (``None`` for an allowed ``module:Id`` id).

    Args:
        env_id: A registered id (``Hopper-v5``) or ``module:Id``.
        env_modules: The modules an operator allowed in ``module:Id`` ids.

    Raises:
        InvalidInput: on ``env_id``, for an unknown or deprecated id, a module that is not
            allowed or not installed.
    """
    if ":" in env_id:
        _check_module_id(env_id, env_modules)
        return None
    try:
        return gymnasium.spec(env_id)
    except gymnasium.error.Error as exc:
        raise InvalidInput(
            "env_id", f"{env_id!r} is not a registered Gymnasium env: {exc}"
        ) from exc


def _check_module_id(env_id: str, env_modules: frozenset[str]) -> None:
    module, _, name = env_id.partition(":")
    if not _MODULE.match(module) or not _ENV_NAME.match(name):
        raise InvalidInput("env_id", f"{env_id!r} is not of the form 'module:EnvId-v0'")
    if name in gymnasium.registry and module.split(".")[0] == "gymnasium":
        raise InvalidInput("env_id", f"{name!r} is registered already; use env_id {name!r}")
    if not _allowed_module(module, env_modules):
        allowed = ", ".join(sorted(env_modules)) or "none"
        raise InvalidInput(
            "env_id",
            f"module {module!r} is not allowed in env ids (allowed: {allowed}); the operator "
            "lists trusted env packages in SIMKNOT_ENV_MODULES",
        )
    top = module.split(".")[0]
    if importlib.machinery.PathFinder.find_spec(top) is None:  # looks, imports nothing
        raise InvalidInput("env_id", f"module {top!r} of {env_id!r} is not installed")


def _json_kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    return "object"


def check_env_kwargs(spec: EnvSpec | None, env_kwargs: dict[str, Any]) -> None:
    """Check ``env_kwargs`` against what the env's constructor accepts.

    Args:
        spec: The registry's spec (``None`` for an allowed ``module:Id`` env, whose kwargs
            only get the checks that need no signature).
        env_kwargs: The task's kwargs for ``gymnasium.make``.

    Raises:
        InvalidInput: on ``env_kwargs.<name>`` for a name the env does not take, a value of
            the wrong JSON type, or ``max_episode_steps`` out of range.
    """
    known = catalog().get(spec.id) if spec is not None else None
    for name, value in env_kwargs.items():
        where = f"env_kwargs.{name}"
        if name == "max_episode_steps":
            if not isinstance(value, int) or isinstance(value, bool):
                raise InvalidInput(where, "must be an integer")
            if not 1 <= value <= MAX_EPISODE_STEPS:
                raise InvalidInput(where, f"must be in [1, {MAX_EPISODE_STEPS:,}]")
            continue
        if name in MAKE_ONLY_KWARGS:
            raise InvalidInput(where, f"{name} is chosen by the workers, not by a task")
        if spec is None:
            continue
        if known is None or name not in known:
            accepted = ", ".join(["max_episode_steps", *sorted(known or {})])
            raise InvalidInput(where, f"{spec.id} does not take {name!r}; it takes {accepted}")
        _check_value(where, spec.id, name, value, known[name])


def _check_value(where: str, env_id: str, name: str, value: Any, parameter: dict[str, Any]) -> None:
    kinds: list[str] = parameter["kinds"]
    given = _json_kind(value)
    if kinds and given not in kinds:
        expected = " or ".join(kinds)
        raise InvalidInput(
            where, f"{env_id} expects {expected} (default {parameter['default']!r}), got {given}"
        )
    bounds = INTEGER_RANGES.get(name)
    if bounds is not None and given == "integer" and not bounds[0] <= value <= bounds[1]:
        raise InvalidInput(where, f"must be in [{bounds[0]}, {bounds[1]}]")
