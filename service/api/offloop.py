"""Large JSON bodies parsed and validated in a worker thread, not on the event loop.

FastAPI validates a declared body model on the event loop even for a sync handler; for a
100,000-point metrics batch that held the loop for ~0.7 s (issue #13). A route that takes
such a body reads the raw bytes instead (``await request.body()``) and calls
:func:`validated` inside its thread. :func:`json_body_openapi` documents the model as the
request body all the same, and :func:`add_body_schemas` puts the definitions of
:data:`OFF_LOOP_MODELS` into the app's OpenAPI components (FastAPI adds only the models it
validates itself; ``tests/service/test_openapi_fuzz.py`` fails on a dangling reference).
"""

from __future__ import annotations

from typing import Any, TypeVar

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError
from pydantic.json_schema import models_json_schema

from contract.worker import (
    MetricBatch,
)

M = TypeVar("M", bound=BaseModel)

_REF = "#/components/schemas/{model}"
OFF_LOOP_MODELS: tuple[type[BaseModel], ...] = (MetricBatch,)
"""The models of the bodies routes validate off the loop."""


def validated(model: type[M], raw: bytes) -> M:
    """``raw`` parsed as ``model``; a 422 exactly like FastAPI's own for a bad body.

    Raises:
        RequestValidationError: invalid JSON or an invalid body.
    """
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        errors = [{**error, "loc": ("body", *error["loc"])} for error in exc.errors()]
        raise RequestValidationError(errors) from None


def json_body_openapi(model: type[BaseModel]) -> dict[str, Any]:
    """``openapi_extra`` for a route whose JSON body is ``model``, validated off the loop."""
    if model not in OFF_LOOP_MODELS:
        raise ValueError(f"add {model.__name__} to OFF_LOOP_MODELS")
    schema = {"$ref": _REF.format(model=model.__name__)}
    return {"requestBody": {"required": True, "content": {"application/json": {"schema": schema}}}}


def add_body_schemas(app: FastAPI) -> None:
    """Make ``app.openapi()`` carry the schemas of :data:`OFF_LOOP_MODELS`."""
    default_openapi = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        document = default_openapi()
        _, definitions = models_json_schema(
            [(model, "validation") for model in OFF_LOOP_MODELS], ref_template=_REF
        )
        components = document.setdefault("components", {}).setdefault("schemas", {})
        for name, schema in definitions.get("$defs", {}).items():
            components.setdefault(name, schema)
        return document

    app.openapi = openapi  # type: ignore[method-assign]
