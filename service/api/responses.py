"""Small helpers for the headers create and accept responses carry."""

from __future__ import annotations

from typing import TypeVar

from fastapi import Response

T = TypeVar("T")


def created(response: Response, location: str, replayed: bool, body: T) -> T:
    """Set ``Location`` and, for an idempotent replay, ``Idempotent-Replayed: true``."""
    response.headers["Location"] = location
    if replayed:
        response.headers["Idempotent-Replayed"] = "true"
    return body
