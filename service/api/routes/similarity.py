"""``/api/v1/similarity-matrices``: JSON, CSV or a PNG heatmap by ``Accept``.

Reading and encoding a matrix runs in the handler thread pool; drawing a heatmap runs in a
thread of its own, one at a time per process (matplotlib is not thread-safe), waiting for its
turn without holding a handler thread. Every representation carries a content ``ETag``; a
request whose ``If-None-Match`` names it gets 304 (and a heatmap is then not drawn at all).
"""

from __future__ import annotations

from typing import Annotated, Literal

import anyio
from fastapi import APIRouter, Header, Query
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from contract.common import Page
from service.api.constants import API_PREFIX
from service.api.deps import (
    DEFAULT_PAGE,
    Cursor,
    IdFilter,
    IdPath,
    Limit,
    PrincipalDep,
    Stores,
    StoresDep,
)
from service.api.negotiation import choose_media_type
from service.api.responses import json_body
from service.render import MAX_PNG_SIDE, Representation, draw, represent
from service.schemas.similarity import SimilarityMatrixOut, SimilarityMatrixSummary

router = APIRouter(prefix=f"{API_PREFIX}/similarity-matrices", tags=["similarity"])

MEDIA_TYPES = ("application/json", "text/csv", "image/png")
FORMATS = {"json": "application/json", "csv": "text/csv", "png": "image/png"}

DRAWING = anyio.CapacityLimiter(1)
"""Heatmaps drawn at once in this process (``service.render`` also holds a lock)."""

GET_DESCRIPTION = f"""\
Targets (rows) × knowledge-base entries (columns), as JSON, CSV (`Accept: text/csv`) or a PNG
heatmap (`Accept: image/png`); `?format=json|csv|png` overrides `Accept`.

A PNG is drawn only for matrices of at most {MAX_PNG_SIDE}×{MAX_PNG_SIDE} cells (beyond: 422
problem+json, naming `format` or `Accept`; read the JSON or CSV instead). Values are written
in the cells of small matrices; larger ones label every k-th row index and entry id.

Each response carries an `ETag` computed from its content; send it back in `If-None-Match`
to get `304 Not Modified` when the matrix has not changed.
"""


@router.get("", response_model=Page[SimilarityMatrixSummary])
def list_matrices(
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
    sequence_id: IdFilter = None,
) -> Response:
    """Similarity matrices in creation order."""
    return json_body(stores.similarity.page(limit, cursor, sequence_id))


@router.get(
    "/{matrix_id}",
    response_model=SimilarityMatrixOut,
    description=GET_DESCRIPTION,
    responses={
        200: {
            "content": {
                "text/csv": {"schema": {"type": "string"}},
                "image/png": {"schema": {"type": "string", "format": "binary"}},
            },
            "description": "The matrix as JSON, CSV or a PNG heatmap.",
        },
        304: {"description": "`If-None-Match` names the current `ETag`."},
        422: {"description": f"A PNG of more than {MAX_PNG_SIDE}×{MAX_PNG_SIDE} cells."},
    },
)
async def get_matrix(
    matrix_id: IdPath,
    stores: StoresDep,
    _: PrincipalDep,
    accept: Annotated[str | None, Header()] = None,
    if_none_match: Annotated[str | None, Header(max_length=2000)] = None,
    format: Annotated[Literal["json", "csv", "png"] | None, Query()] = None,
) -> Response:
    """Targets (rows) × knowledge-base entries (columns)."""
    media_type = FORMATS[format] if format else choose_media_type(accept, MEDIA_TYPES)
    field = "format" if format else "Accept"
    representation = await run_in_threadpool(_read, stores, matrix_id, media_type, field)
    if representation.body is None and not _matches(if_none_match, representation.etag):
        representation = await anyio.to_thread.run_sync(draw, representation, limiter=DRAWING)
    return _respond(representation, if_none_match)


def _read(stores: Stores, matrix_id: int, media_type: str, field: str) -> Representation:
    """The matrix (from the store's cache while current) in ``media_type``."""
    return represent(stores.similarity.get(matrix_id), media_type, field)


def _matches(if_none_match: str | None, etag: str) -> bool:
    """Whether ``If-None-Match`` names ``etag`` (weak comparison, RFC 9110 §13.1.2)."""
    if not if_none_match:
        return False
    tags = {tag.strip().removeprefix("W/") for tag in if_none_match.split(",")}
    return "*" in tags or etag in tags


def _respond(representation: Representation, if_none_match: str | None) -> Response:
    """The representation, or 304 when ``If-None-Match`` names it; its ``ETag`` either way."""
    headers = {"ETag": representation.etag, "Cache-Control": "private, no-cache", "Vary": "Accept"}
    if _matches(if_none_match, representation.etag):
        return Response(status_code=304, headers=headers)
    return Response(representation.body, media_type=representation.media_type, headers=headers)
