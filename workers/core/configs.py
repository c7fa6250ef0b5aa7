"""JSON round trips of the typed config dataclasses (SAC, ReBA, models)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

ConfigT = TypeVar("ConfigT")


def config_to_dict(config: Any) -> dict[str, Any]:
    """A config dataclass as plain JSON (tuples become lists when serialised)."""
    return {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}


def config_from_dict(cls: type[ConfigT], values: Mapping[str, Any], what: str) -> ConfigT:
    """Rebuild ``cls`` from :func:`config_to_dict`'s output; unknown keys are an error.

    Lists are turned back into tuples for the fields whose default is a tuple.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(f"unknown {what} settings: {', '.join(unknown)}")
    converted = {
        name: tuple(value)
        if isinstance(value, list) and isinstance(fields[name].default, tuple)
        else value
        for name, value in values.items()
    }
    return cls(**converted)
