"""``/api/v1/artifacts``: metadata, and the bytes streamed from the artifact store."""

from __future__ import annotations

from fastapi import APIRouter, Response
from fastapi.responses import StreamingResponse

from service.api.constants import API_PREFIX
from service.api.deps import DEFAULT_PAGE, Cursor, Limit, PrincipalDep, StoresDep
from service.api.responses import json_body
from service.schemas.artifacts import ArtifactOut
from service.schemas.common import Page

router = APIRouter(prefix=f"{API_PREFIX}/artifacts", tags=["artifacts"])


@router.get("", response_model=Page[ArtifactOut])
async def list_artifacts(
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
    job_id: int | None = None,
) -> Response:
    """Artifacts (policies, datasets, checkpoints, figures) in creation order."""
    return json_body(stores.artifacts.page(limit, cursor, job_id))


@router.get("/{artifact_id}", response_model=ArtifactOut)
async def get_artifact(artifact_id: int, stores: StoresDep, _: PrincipalDep) -> Response:
    """An artifact's URI, size, SHA-256 and metadata."""
    return json_body(stores.artifacts.get(artifact_id))


@router.get(
    "/{artifact_id}/content",
    response_class=StreamingResponse,
    responses={200: {"content": {"application/octet-stream": {}}}},
)
def get_artifact_content(artifact_id: int, stores: StoresDep, _: PrincipalDep) -> StreamingResponse:
    """The artifact's bytes (409 until a worker has stored them)."""
    artifact, chunks = stores.artifacts.content(artifact_id)
    headers = {"Content-Disposition": f'attachment; filename="{artifact.filename}"'}
    if artifact.sha256:
        headers["ETag"] = f'"{artifact.sha256}"'
    if artifact.size_bytes is not None:
        headers["Content-Length"] = str(artifact.size_bytes)
    return StreamingResponse(chunks, media_type=artifact.media_type, headers=headers)
