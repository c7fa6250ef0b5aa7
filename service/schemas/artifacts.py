"""Artifact bodies."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import Field

from contract.common import Output


class ArtifactOut(Output):
    """A file's metadata; ``GET /artifacts/{id}/content`` streams its bytes once ``stored``."""

    id: int
    kind: str
    filename: str
    media_type: str
    uri: str | None
    size_bytes: int | None
    sha256: str | None
    metadata: dict[str, Any] = Field(validation_alias="meta")
    job_id: int | None
    stored: bool = False
    created_at: datetime
