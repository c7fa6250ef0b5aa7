"""Sequence files: ``simknot submit``'s YAML (or JSON), read as JSON values and checked.

The client's ``submit_sequence`` and the CLI read them the same way. A task written inline is
registered by the service with the sequence; a task given as ``{id: N}`` refers to one that
exists.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

SEQUENCE_KEYS = {
    "name",
    "method",
    "budget",
    "seeds",
    "knowledge_base",
    "tasks",
    "baseline",
    "guard",
    "discrete_similarity",
}


class SequenceFileError(ValueError):
    """A sequence file that cannot be read or is not a sequence; the message says why."""


def sequence_body(document: Any) -> dict[str, Any]:
    """The ``POST /sequences`` body of a sequence file."""
    if not isinstance(document, dict):
        raise SequenceFileError(
            "a sequence file is a mapping with name, tasks, method, budget, seeds"
        )
    unknown = sorted(set(document) - SEQUENCE_KEYS)
    if unknown:
        raise SequenceFileError(f"unknown keys in the sequence file: {', '.join(unknown)}")
    body = {k: v for k, v in document.items() if k != "knowledge_base"}
    kb = document.get("knowledge_base")
    if isinstance(kb, str):
        raise SequenceFileError(
            "knowledge_base is a path: that is for offline runs (simknot lifelong); "
            "give an id or null"
        )
    body["knowledge_base_id"] = kb
    tasks = document.get("tasks")
    if not isinstance(tasks, list) or not tasks:
        raise SequenceFileError("tasks must be a non-empty list")
    body["tasks"] = [t["id"] if isinstance(t, dict) and set(t) == {"id"} else t for t in tasks]
    return body


NON_JSON_TAGS = ("binary", "set", "omap", "pairs", "timestamp")
"""YAML types a JSON body cannot carry: refused with their position, not guessed at."""


class NonJsonTagError(ValueError):
    """A YAML value of a type JSON does not have (``!!binary``, ``!!set``...)."""


def _refuse_tag(loader: Any, node: Any) -> Any:
    tag = node.tag.rsplit(":", 1)[-1]
    mark = node.start_mark
    raise NonJsonTagError(
        f"line {mark.line + 1}, column {mark.column + 1}: a !!{tag} value cannot be sent as "
        "JSON; write it as plain text, a list or a mapping"
    )


def _json_loader() -> Any:
    """A safe YAML loader that yields only JSON values.

    Unquoted dates stay text (``2024-05-01``, as the service's JSON would have them);
    ``!!binary``, ``!!set``, ``!!omap``, ``!!pairs`` and ``!!timestamp`` are refused.
    """
    import yaml

    loader: Any = type("JsonLoader", (yaml.SafeLoader,), {})  # SafeLoader less YAML-only types
    loader.yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if not tag.endswith(":timestamp")]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    for tag in NON_JSON_TAGS:
        loader.add_constructor(f"tag:yaml.org,2002:{tag}", _refuse_tag)
    return loader


def load_sequence_file(path: Path) -> Any:
    """The document in a sequence file, as JSON values.

    Raises:
        SequenceFileError: the file cannot be read, is not UTF-8, is not YAML, or holds values JSON
            cannot carry (dates given as ``!!timestamp``, ``!!binary``, ``!!set``, NaN...).
    """
    import yaml

    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise SequenceFileError(f"cannot read {path}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        why = f"byte {exc.start}: {exc.reason}"
        raise SequenceFileError(f"{path} is not UTF-8 text ({why})") from exc
    try:
        document = yaml.load(text, Loader=_json_loader())  # a SafeLoader, less YAML-only types
    except yaml.YAMLError as exc:
        raise SequenceFileError(f"{path} is not valid YAML: {exc}") from exc
    except NonJsonTagError as exc:
        raise SequenceFileError(f"{path}, {exc}") from exc
    except RecursionError as exc:
        raise SequenceFileError(f"{path} is nested too deeply") from exc
    try:
        json.dumps(document, allow_nan=False)
    except (TypeError, ValueError) as exc:  # NaN, infinities, a cycle of anchors
        raise SequenceFileError(f"{path} holds a value JSON cannot carry: {exc}") from exc
    return document
