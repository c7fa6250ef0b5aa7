"""Artifacts: metadata in the database, bytes in the artifact storage.

A file name is one path component that a browser, a shell and a file system all take as it
is: any Unicode text (``图.png``) of at most 255 UTF-8 bytes, without control or format
characters (CR, LF, NUL, bidi overrides...), line or paragraph separators, ``/``, a backslash
or ``..``, and not ``.``. A media type is ``type/subtype`` with optional ``; name=value``
parameters, in ASCII.
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Iterator
from typing import IO

from sqlalchemy import select
from sqlalchemy.orm import Session

from contract.common import Page
from contract.worker import (
    ArtifactCreate,
)
from service.artifact_storage import (
    ArtifactStorage,
    Content,
    ContentMissingError,
    NotAFileError,
    digest_and_size,
)
from service.db.models import Artifact, Job
from service.errors import Conflict, InvalidInput, NotFound
from service.schemas.artifacts import ArtifactOut
from service.store.context import StoreContext
from service.store.idempotency import IdempotencyKey, find_replay, remember, request_hash
from service.store.pagination import paginate

MAX_FILENAME_BYTES = 255  # NAME_MAX of Linux, macOS and most file systems
_REFUSED_CATEGORIES = {"Cc", "Cf", "Cs", "Zl", "Zp"}  # controls, format, surrogates, breaks
_TOKEN = r"[!#$%&'*+.^_`|~0-9A-Za-z-]+"
_QUOTED = r'"(?:[\t !#-\[\]-~]|\\[\t -~])*"'
MEDIA_TYPE = re.compile(rf"{_TOKEN}/{_TOKEN}(?:[ \t]*;[ \t]*{_TOKEN}=(?:{_TOKEN}|{_QUOTED}))*")
"""RFC 9110 ``media-type``: ``type/subtype`` and parameters (no CR/LF, no non-ASCII)."""


def filename_problem(name: str) -> str | None:
    """Why ``name`` cannot be an artifact's file name (the module's rules), or ``None``."""
    if name == "." or ".." in name:
        return "must not be '.' or contain '..'"
    for char in name:
        if char in "/\\":
            return "must not contain '/' or '\\' (it is one file name, not a path)"
        if unicodedata.category(char) in _REFUSED_CATEGORIES:
            return f"must not contain control or format characters (U+{ord(char):04X})"
    if len(name.encode()) > MAX_FILENAME_BYTES:
        return f"is over {MAX_FILENAME_BYTES} bytes in UTF-8"
    return None


def check_artifact_fields(filename: str, media_type: str) -> None:
    """Refuse a file name or media type the module's rules do not allow.

    Raises:
        InvalidInput: on ``filename`` or ``media_type``.
    """
    problem = filename_problem(filename)
    if problem is not None:
        raise InvalidInput("filename", problem)
    if not MEDIA_TYPE.fullmatch(media_type):
        raise InvalidInput("media_type", "not a media type such as application/octet-stream")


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
        """Record an artifact (worker); with ``uri`` its bytes are already in the store.

        Raises:
            InvalidInput: a file name or media type the module's rules refuse, an unknown
                ``job_id``, or a ``uri`` outside the store.
        """
        check_artifact_fields(body.filename, body.media_type)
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
            if filename_problem(artifact.filename) is not None:  # registered before the rules
                raise Conflict(
                    f"artifact {artifact_id}'s file name {artifact.filename!r} cannot be stored; "
                    "register the file again under a valid name"
                )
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
        """An artifact's metadata and its bytes (``opened`` without the length)."""
        artifact, opened = self.opened(artifact_id)
        return artifact, opened.chunks

    def opened(self, artifact_id: int) -> tuple[ArtifactOut, Content]:
        """An artifact's metadata and its opened bytes, checked before any byte is sent.

        Raises:
            NotFound: no such artifact, or its bytes are gone from the store.
            Conflict: no bytes yet, or its ``uri`` names a folder or lies outside the store.
        """
        artifact = self.get(artifact_id)
        if artifact.uri is None:
            raise Conflict(f"artifact {artifact_id} has no content yet")
        try:
            return artifact, self.storage.open(artifact.uri)
        except ContentMissingError as exc:
            raise NotFound("content of artifact", artifact_id) from exc
        except NotAFileError as exc:
            raise Conflict(f"artifact {artifact_id} cannot be read: {exc}") from exc
        except ValueError as exc:
            raise Conflict(f"artifact {artifact_id} is not in this service's store: {exc}") from exc

    @staticmethod
    def _get(session: Session, artifact_id: int) -> Artifact:
        artifact = session.get(Artifact, artifact_id)
        if artifact is None:
            raise NotFound("artifact", artifact_id)
        return artifact
