"""Responses built from schemas once.

Handlers return these instead of the schema itself: FastAPI would otherwise validate the
returned model again (in a worker thread, for a sync handler) before serialising it. Each
route still declares ``response_model`` for the OpenAPI document.
"""

from __future__ import annotations

from fastapi import Response
from pydantic import BaseModel

JSON = "application/json"


def json_body(
    model: BaseModel, status_code: int = 200, headers: dict[str, str] | None = None
) -> Response:
    """``model`` as a JSON response."""
    return Response(
        model.model_dump_json(), status_code=status_code, media_type=JSON, headers=headers
    )


def created(model: BaseModel, location: str, replayed: bool, status_code: int = 201) -> Response:
    """A create's answer: ``Location`` and, for an idempotent replay, ``Idempotent-Replayed``."""
    headers = {"Location": location}
    if replayed:
        headers["Idempotent-Replayed"] = "true"
    return json_body(model, status_code, headers)
