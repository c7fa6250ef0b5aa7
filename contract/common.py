"""Shared pieces of request and response bodies."""

from __future__ import annotations

import math
from typing import Annotated, Any, Final, Generic, TypeVar

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

T = TypeVar("T")

MAX_ID: Final = 2**31 - 1
"""The largest id (PostgreSQL ``integer``); every id in a path, query, body or cursor is ≤ it."""
MAX_JSON_DEPTH: Final = 32
"""How deep any request body may nest objects and arrays (the deepest real one is ~8)."""
MAX_JSON_NODES: Final = 1_000_000
"""How many values (objects, arrays, scalars) one request body may hold."""
MAX_KEY_LENGTH: Final = 200
"""The longest object key in a free-form JSON field."""


Name = Annotated[str, Field(min_length=1, max_length=200)]
# strict: JSON true is not 1, "7" is not 7 (ints still pass as floats)
FiniteFloat = Annotated[float, Field(allow_inf_nan=False, strict=True)]
Seed = Annotated[int, Field(ge=0, lt=2**31, strict=True)]
ResourceId = Annotated[int, Field(ge=1, le=MAX_ID, strict=True)]
MAX_STEPS: Final = 10**9
"""The most env steps (or episodes, updates) one number of a request may ask for."""
Steps = Annotated[int, Field(ge=1, le=MAX_STEPS, strict=True)]
MAX_BYTES: Final = 2**53 - 1
"""The largest byte count a body may state (exact in every JSON reader)."""


def _distinct(seeds: list[int]) -> list[int]:
    if len(set(seeds)) != len(seeds):
        raise ValueError("seeds must be distinct")
    return seeds


Seeds = Annotated[
    list[Seed],
    Field(default_factory=lambda: [0], min_length=1, max_length=64),
    AfterValidator(_distinct),
]
"""1 to 64 distinct seeds (default ``[0]``)."""


class NotPlainJsonError(ValueError):
    """A request value JSON columns and responses cannot hold, and where it is."""

    def __init__(self, path: tuple[str | int, ...], message: str) -> None:
        super().__init__(message)
        self.path = path
        self.message = message

    def as_validation_error(self) -> PydanticCustomError:
        """The error pydantic reports; ``service.api.problems`` appends ``path`` to its field."""
        return PydanticCustomError(
            "plain_json", "{message}", {"message": self.message, "path": list(self.path)}
        )


def check_plain_json(document: Any) -> None:
    """Refuse what JSON columns and responses cannot hold, before any other validation.

    Walks ``document`` without recursion (a hostile body can nest thousands of levels), so a
    too-deep one is a clear error, not a ``RecursionError`` or a response that cannot be
    serialised later.

    Raises:
        NotPlainJsonError: a value nests deeper than ``MAX_JSON_DEPTH``, the document holds more
            than ``MAX_JSON_NODES`` values, a key is longer than ``MAX_KEY_LENGTH``, a string
            or key holds NUL, or a number is NaN or infinite.
    """
    stack: list[tuple[Any, tuple[str | int, ...]]] = [(document, ())]
    nodes = 0
    while stack:
        node, path = stack.pop()
        nodes += 1
        if nodes > MAX_JSON_NODES:
            raise NotPlainJsonError((), f"the body holds more than {MAX_JSON_NODES:,} values")
        if len(path) > MAX_JSON_DEPTH:
            raise NotPlainJsonError(path, f"nests deeper than {MAX_JSON_DEPTH} levels; flatten it")
        if isinstance(node, str):
            if "\x00" in node:
                raise NotPlainJsonError(path, "contains a NUL character (\\u0000)")
        elif isinstance(node, float):
            if not math.isfinite(node):
                raise NotPlainJsonError(path, f"is {node}; NaN and infinities are not allowed")
        elif isinstance(node, dict):
            for key, child in node.items():
                if isinstance(key, str) and "\x00" in key:
                    raise NotPlainJsonError(path, "has a key with a NUL character (\\u0000)")
                if isinstance(key, str) and len(key) > MAX_KEY_LENGTH:
                    message = f"has a key longer than {MAX_KEY_LENGTH} characters"
                    raise NotPlainJsonError(path, message)
                stack.append((child, (*path, str(key))))
        elif isinstance(node, list | tuple):
            stack.extend((child, (*path, index)) for index, child in enumerate(node))


def _plain_json_object(value: Any) -> Any:
    try:
        check_plain_json(value)
    except NotPlainJsonError as exc:
        raise exc.as_validation_error() from None
    return value


JsonObject = Annotated[dict[str, Any], BeforeValidator(_plain_json_object)]
"""A free-form JSON object: finite numbers, no NUL, at most ``MAX_JSON_DEPTH`` deep."""


class Input(BaseModel):
    """Base of request bodies: unknown fields are errors, so typos do not pass silently.

    The whole body is checked by :func:`check_plain_json` before its fields are validated.
    """

    model_config = ConfigDict(extra="forbid")

    @model_validator(mode="before")
    @classmethod
    def _plain_json(cls, data: Any) -> Any:
        return _plain_json_object(data)


class Output(BaseModel):
    """Base of response bodies, built from ORM rows."""

    model_config = ConfigDict(from_attributes=True)


class Page(BaseModel, Generic[T]):
    """One page of a list; pass ``next_cursor`` as ``?cursor=`` for the next (``None``: last)."""

    items: list[T]
    next_cursor: str | None


class Problem(BaseModel):
    """An RFC 9457 problem document (``application/problem+json``)."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str
    instance: str | None = None
    errors: list[dict[str, Any]] | None = None
