"""Artifacts: metadata in the database, bytes in the artifact storage."""

from __future__ import annotations

from collections.abc import Iterator
from typing import IO

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.artifact_storage import ArtifactStorage, digest_and_size
from service.db.models import Artifact, Job
from service.errors import Conflict, InvalidInput, NotFound
from service.schemas.artifacts import ArtifactOut
from service.schemas.common import Page
from service.schemas.worker import ArtifactCreate
from service.store.context import StoreContext
from service.store.idempotency import IdempotencyKey, find_replay, remember, request_hash
from service.store.pagination import paginate


def _out(artifact: Artifact) -> ArtifactOut:
    out = ArtifactOut.model_validate(artifact)
    out.stored = artifact.uri is not None
    return out


class ArtifactStore:
    """Artifact metadata and content."""

    def __init__(self, ctx: StoreContext, storage: ArtifactStorage) -> None:
        self.ctx = ctx
        self.storage = storage

    def register(self, body: ArtifactCreate, key: IdempotencyKey) -> tuple[ArtifactOut, bool]:
        """Record an artifact (worker); with ``uri`` its bytes are already in the store."""
        fingerprint = request_hash(body.model_dump(mode="json"))
        with self.ctx.writing() as session:
            replayed = find_replay(session, key, "artifact", fingerprint)
            if replayed is not None:
                return _out(self._get(session, replayed)), True
            if body.job_id is not None and session.get(Job, body.job_id) is None:
                raise InvalidInput("job_id", f"job {body.job_id} does not exist")
            if body.uri is not None and not self.storage.owns(body.uri):
                raise InvalidInput("uri", f"{body.uri!r} is not in this service's artifact store")
            artifact = Artifact(
                kind=body.kind,
                filename=body.filename,
                media_type=body.media_type,
                uri=body.uri,
                size_bytes=body.size_bytes,
                sha256=body.sha256,
                meta=body.metadata,
                job_id=body.job_id,
            )
            session.add(artifact)
            session.flush()
            remember(session, key, "artifact", fingerprint, artifact.id)
            return _out(artifact), False

    def upload(self, artifact_id: int, source: IO[bytes]) -> ArtifactOut:
        """Store an artifact's bytes; the same bytes again are a no-op, other bytes a 409."""
        sha256, size = digest_and_size(source)
        with self.ctx.reading() as session:
            artifact = self._get(session, artifact_id)
            if artifact.uri is not None:
                if artifact.sha256 == sha256:
                    return _out(artifact)
                raise Conflict(f"artifact {artifact_id} is already stored with other bytes")
            if artifact.sha256 is not None and artifact.sha256 != sha256:
                raise InvalidInput("body", f"SHA-256 {sha256} differs from the registered one")
            key = f"{artifact_id}/{artifact.filename}"
        uri = self.storage.put(key, source)
        with self.ctx.writing() as session:
            artifact = self._get(session, artifact_id)
            artifact.uri, artifact.sha256, artifact.size_bytes = uri, sha256, size
            return _out(artifact)

    def get(self, artifact_id: int) -> ArtifactOut:
        """One artifact's metadata."""
        with self.ctx.reading() as session:
            return _out(self._get(session, artifact_id))

    def page(self, limit: int, cursor: str | None, job_id: int | None) -> Page[ArtifactOut]:
        """Artifacts in creation order."""
        statement = select(Artifact)
        if job_id is not None:
            statement = statement.where(Artifact.job_id == job_id)
        with self.ctx.reading() as session:
            rows, next_cursor = paginate(session, statement, Artifact.id, limit, cursor)
            return Page(items=[_out(a) for a in rows], next_cursor=next_cursor)

    def content(self, artifact_id: int) -> tuple[ArtifactOut, Iterator[bytes]]:
        """An artifact's metadata and its bytes (409 until they are stored)."""
        artifact = self.get(artifact_id)
        if artifact.uri is None:
            raise Conflict(f"artifact {artifact_id} has no content yet")
        return artifact, self.storage.open(artifact.uri)

    @staticmethod
    def _get(session: Session, artifact_id: int) -> Artifact:
        artifact = session.get(Artifact, artifact_id)
        if artifact is None:
            raise NotFound("artifact", artifact_id)
        return artifact
