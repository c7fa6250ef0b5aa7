"""Checks of a task's env id and kwargs that need no environment built.

Plain ids are looked up in Gymnasium's registry (which names entry points as strings, so no
MuJoCo is imported). ``module:Id`` ids need their module imported to register; the service
only checks that the module exists and leaves the id to the probe job a worker runs. Kwargs
whose name the registry gives a default for must match that default's JSON type.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import gymnasium
from gymnasium.envs.registration import EnvSpec

from service.errors import InvalidInput


def check_env_id(env_id: str) -> EnvSpec | None:
    """The registry's spec for ``env_id`` (``None`` for a ``module:Id`` id, checked later).

    Raises:
        InvalidInput: on ``env_id``, for an unknown or deprecated id or a missing module.
    """
    if ":" in env_id:
        module, _, name = env_id.partition(":")
        if not module or not name:
            raise InvalidInput("env_id", f"{env_id!r} is not of the form 'module:EnvId-v0'")
        try:
            found = importlib.util.find_spec(module)
        except (ImportError, ValueError):
            found = None
        if found is None:
            raise InvalidInput("env_id", f"module {module!r} of {env_id!r} is not installed")
        return None
    try:
        return gymnasium.spec(env_id)
    except gymnasium.error.Error as exc:
        raise InvalidInput(
            "env_id", f"{env_id!r} is not a registered Gymnasium env: {exc}"
        ) from exc


def _json_kind(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int | float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list | tuple):
        return "array"
    if isinstance(value, dict):
        return "object"
    return "other"


def check_env_kwargs(spec: EnvSpec | None, env_kwargs: dict[str, Any]) -> None:
    """Compare kwargs with the registered defaults' types (``None`` defaults accept anything).

    Raises:
        InvalidInput: on ``env_kwargs.<name>`` for a value of the wrong JSON type.
    """
    if spec is None:
        return
    for name, value in env_kwargs.items():
        default = spec.kwargs.get(name)
        if default is None or value is None:
            continue
        expected, given = _json_kind(default), _json_kind(value)
        if expected != "other" and expected != given:
            raise InvalidInput(
                f"env_kwargs.{name}",
                f"{spec.id} expects a {expected} (default {default!r}), got a {given}",
            )
