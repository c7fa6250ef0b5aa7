"""The keyword arguments each registered Gymnasium env accepts, as data the service can check.

The service validates a task's ``env_kwargs`` before a worker ever builds the env, but it must
not import MuJoCo or any env module to do so (``tests/service/test_import_boundary.py``). So the
constructors' signatures are read here, once, and committed as ``service/env_kwargs.json``;
``tests/workers/core/envs/test_catalog.py`` fails when the installed Gymnasium no longer matches
it. Regenerate with::

    python -m workers.core.envs.catalog > service/env_kwargs.json

Left out on purpose (never settable from a request): rendering (``render_mode``, cameras,
sizes) and anything that names a file (``xml_file``), since a worker would open whatever path
it is given. Envs whose constructor cannot be imported here, or that take only ``*args`` /
``**kwargs`` (the ``-v2``/``-v3`` MuJoCo stubs, compatibility wrappers), get no entry: the
service then accepts no keyword arguments for them beyond ``max_episode_steps``.
"""

from __future__ import annotations

import inspect
import json
import sys
import types
import typing
from typing import Any, Final

import gymnasium
from gymnasium.envs.registration import EnvSpec, load_env_creator

UNSETTABLE: Final[frozenset[str]] = frozenset(
    {
        "render_mode",
        "xml_file",
        "default_camera_config",
        "camera_id",
        "camera_name",
        "width",
        "height",
        "visual_options",
        "max_geom",
    }
)
"""Constructor parameters a request may never set (rendering, file paths)."""

_KINDS: Final[dict[type, str]] = {
    bool: "boolean",
    int: "integer",
    float: "number",
    str: "string",
    list: "array",
    tuple: "array",
    dict: "object",
    type(None): "null",
}


def kinds_of_annotation(annotation: Any) -> set[str]:
    """The JSON kinds a type annotation admits (empty: unknown, anything goes)."""
    if annotation is inspect.Parameter.empty or annotation is typing.Any:
        return set()
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        parts = [kinds_of_annotation(arg) for arg in typing.get_args(annotation)]
        return set() if any(not part for part in parts) else set().union(*parts)
    base = origin if origin is not None else annotation
    kind = _KINDS.get(base) if isinstance(base, type) else None
    if kind is None:
        return set()
    return {"integer", "number"} if kind == "number" else {kind}


def kind_of_value(value: Any) -> str | None:
    """The JSON kind of a default value (``None`` for values JSON cannot hold)."""
    for python_type, kind in _KINDS.items():
        if type(value) is python_type:
            return kind
    return None


def _json_default(value: Any) -> Any:
    """A default as JSON (tuples as arrays), or ``None`` if it has no JSON form."""
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError):
        return None


def parameters_of(spec: EnvSpec) -> dict[str, dict[str, Any]] | None:
    """The settable parameters of ``spec``'s constructor, or ``None`` if they are unknown."""
    try:
        creator = (
            load_env_creator(spec.entry_point)
            if isinstance(spec.entry_point, str)
            else spec.entry_point
        )
        if creator is None:
            return None
        target = creator.__init__ if inspect.isclass(creator) else creator
        signature = inspect.signature(target, eval_str=True)
    except Exception:  # a missing optional dependency (Box2D, jax, mujoco-py) or a stub
        return None
    named = [
        parameter
        for parameter in signature.parameters.values()
        if parameter.name != "self"
        and parameter.kind in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY)
    ]
    if not named:
        return None
    found: dict[str, dict[str, Any]] = {}
    for parameter in named:
        if parameter.name in UNSETTABLE:
            continue
        default = spec.kwargs.get(parameter.name, parameter.default)
        kinds = kinds_of_annotation(parameter.annotation)
        if default is not inspect.Parameter.empty:
            default_kind = kind_of_value(default)
            if kinds and default_kind is not None:
                kinds.add(default_kind)
            elif not kinds and default_kind not in (None, "null"):
                # unannotated: a default of 0 does not make 0.5 wrong
                numeric = default_kind in ("integer", "number")
                kinds = {"integer", "number"} if numeric else {default_kind}
        found[parameter.name] = {
            "kinds": sorted(kinds),
            "default": None if default is inspect.Parameter.empty else _json_default(default),
        }
    return found


def _registered_by_gymnasium(spec: EnvSpec) -> bool:
    """Whether ``spec``'s entry point is one of Gymnasium's own (or an installed plugin's).

    Those are named by strings; a class or function, or a ``workers.`` module, was registered
    by code this process ran.
    """
    entry = spec.entry_point
    return isinstance(entry, str) and not entry.startswith("workers.")


def build_catalog() -> dict[str, Any]:
    """Every env id Gymnasium itself registers, with known parameters, and its version.

    Ids that a module registered on import (``workers.core.envs.twins``, a user's env module)
    are left out: the catalog is of the installed Gymnasium, whatever else this process
    imported.
    """
    envs = {}
    for env_id in sorted(gymnasium.registry):
        if not _registered_by_gymnasium(gymnasium.registry[env_id]):
            continue
        parameters = parameters_of(gymnasium.registry[env_id])
        if parameters is not None:
            envs[env_id] = parameters
    return {"gymnasium": gymnasium.__version__, "envs": envs}


def main() -> None:
    """Print the catalog as JSON (what ``service/env_kwargs.json`` holds)."""
    json.dump(build_catalog(), sys.stdout, indent=1, sort_keys=True)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
