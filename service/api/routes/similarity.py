"""``/api/v1/similarity-matrices``: JSON, CSV or a PNG heatmap by ``Accept``."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Header, Query
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from service.api.constants import API_PREFIX
from service.api.deps import DEFAULT_PAGE, Cursor, Limit, PrincipalDep, StoresDep
from service.api.negotiation import choose_media_type
from service.api.responses import json_body
from service.render import matrix_csv, matrix_png
from service.schemas.common import Page
from service.schemas.similarity import SimilarityMatrixOut, SimilarityMatrixSummary

router = APIRouter(prefix=f"{API_PREFIX}/similarity-matrices", tags=["similarity"])

MEDIA_TYPES = ("application/json", "text/csv", "image/png")
FORMATS = {"json": "application/json", "csv": "text/csv", "png": "image/png"}


@router.get("", response_model=Page[SimilarityMatrixSummary])
async def list_matrices(
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
    sequence_id: int | None = None,
) -> Response:
    """Similarity matrices in creation order."""
    return json_body(stores.similarity.page(limit, cursor, sequence_id))


@router.get(
    "/{matrix_id}",
    response_model=SimilarityMatrixOut,
    responses={
        200: {
            "content": {
                "text/csv": {"schema": {"type": "string"}},
                "image/png": {"schema": {"type": "string", "format": "binary"}},
            },
            "description": "The matrix as JSON, CSV (``Accept: text/csv``) or a PNG heatmap "
            "(``Accept: image/png``); ``?format=`` overrides ``Accept``.",
        }
    },
)
async def get_matrix(
    matrix_id: int,
    stores: StoresDep,
    _: PrincipalDep,
    accept: Annotated[str | None, Header()] = None,
    format: Annotated[Literal["json", "csv", "png"] | None, Query()] = None,
) -> Response:
    """Targets (rows) × knowledge-base entries (columns)."""
    media_type = FORMATS[format] if format else choose_media_type(accept, MEDIA_TYPES)
    matrix = stores.similarity.get(matrix_id)
    if media_type == "text/csv":
        return Response(matrix_csv(matrix), media_type="text/csv")
    if media_type == "image/png":
        png = await run_in_threadpool(matrix_png, matrix)  # matplotlib: ~0.1 s, off the loop
        return Response(png, media_type="image/png")
    return Response(matrix.model_dump_json(), media_type="application/json")
