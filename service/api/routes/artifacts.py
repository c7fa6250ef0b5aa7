"""``/api/v1/artifacts``: metadata, and the bytes streamed from the artifact store.

A download is always an attachment, never rendered: ``Content-Disposition: attachment`` with
the name as RFC 6266 wants it (an ASCII ``filename`` and, for any other name, the exact one in
``filename*=UTF-8''...``), ``X-Content-Type-Options: nosniff`` and a sandboxing
``Content-Security-Policy``, so a worker's ``text/html`` or SVG cannot run in the API's origin.
"""

from __future__ import annotations

import re
import unicodedata
from urllib.parse import quote

from fastapi import APIRouter, Response
from fastapi.responses import StreamingResponse

from contract.common import Page
from service.api.constants import API_PREFIX
from service.api.deps import DEFAULT_PAGE, Cursor, IdFilter, IdPath, Limit, PrincipalDep, StoresDep
from service.api.responses import json_body
from service.schemas.artifacts import ArtifactOut
from service.store.artifacts import MEDIA_TYPE

router = APIRouter(prefix=f"{API_PREFIX}/artifacts", tags=["artifacts"])

_QUOTABLE = re.compile(r"[ !#$&-\[\]-~]+")
"""Printable ASCII a ``filename="..."`` carries as it is: no ``"``, ``\\`` or ``%``."""
_ATTR_CHARS = "!#$&+^`|"  # RFC 8187 attr-char besides letters, digits and "-._~"
DOWNLOAD_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": "default-src 'none'; sandbox",
}


def _ascii_fallback(filename: str) -> str:
    """``filename`` in quotable ASCII: accents dropped, any other character an ``_``."""
    decomposed = unicodedata.normalize("NFKD", filename)
    plain = "".join(c for c in decomposed if not unicodedata.combining(c))
    return "".join(c if _QUOTABLE.fullmatch(c) else "_" for c in plain)


def content_disposition(filename: str) -> str:
    """``attachment`` with ``filename``, safe for any name (RFC 6266, RFC 8187).

    A name of quotable ASCII is sent as ``filename="..."`` alone; any other gets an ASCII
    fallback there and the exact name percent-encoded as ``filename*=UTF-8''...``.
    """
    if _QUOTABLE.fullmatch(filename):
        return f'attachment; filename="{filename}"'
    encoded = quote(filename, safe=_ATTR_CHARS, errors="replace")
    return f"attachment; filename=\"{_ascii_fallback(filename)}\"; filename*=UTF-8''{encoded}"


@router.get("", response_model=Page[ArtifactOut])
async def list_artifacts(
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
    job_id: IdFilter = None,
) -> Response:
    """Artifacts (policies, datasets, checkpoints, figures) in creation order."""
    return json_body(stores.artifacts.page(limit, cursor, job_id))


@router.get("/{artifact_id}", response_model=ArtifactOut)
async def get_artifact(artifact_id: IdPath, stores: StoresDep, _: PrincipalDep) -> Response:
    """An artifact's URI, size, SHA-256 and metadata."""
    return json_body(stores.artifacts.get(artifact_id))


@router.get(
    "/{artifact_id}/content",
    response_class=StreamingResponse,
    responses={200: {"content": {"application/octet-stream": {}}}},
)
def get_artifact_content(
    artifact_id: IdPath, stores: StoresDep, _: PrincipalDep
) -> StreamingResponse:
    """The artifact's bytes, as an attachment.

    409 until a worker has stored them (or when its ``uri`` names a folder); 404 when they
    are gone from the store. Both are known before the response starts, never mid-body.
    """
    artifact, content = stores.artifacts.opened(artifact_id)
    headers = {
        **DOWNLOAD_HEADERS,
        "Content-Disposition": content_disposition(artifact.filename),
        "Content-Length": str(content.size),
    }
    if artifact.sha256:
        headers["ETag"] = f'"{artifact.sha256}"'
    media_type = artifact.media_type  # one registered before types were checked: opaque bytes
    if not MEDIA_TYPE.fullmatch(media_type):
        media_type = "application/octet-stream"
    return StreamingResponse(content.chunks, media_type=media_type, headers=headers)
