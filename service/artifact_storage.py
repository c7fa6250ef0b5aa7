"""Where artifact bytes live: a local folder (embedded default) or an S3-compatible bucket.

The database keeps only each artifact's URI and metadata. ``file://`` URIs point into the
local folder; ``s3://bucket/key`` URIs into a bucket (boto3 is imported only when one is
configured, so the embedded default needs no S3 client).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any, Protocol
from urllib.parse import unquote, urlparse

CHUNK = 1024 * 1024


class ArtifactStorage(Protocol):
    """Bytes by key in, URIs out."""

    def put(self, key: str, source: IO[bytes]) -> str:
        """Store ``source`` (read to its end) under ``key``; its URI."""

    def open(self, uri: str) -> Iterator[bytes]:
        """The bytes behind ``uri``, in chunks."""

    def owns(self, uri: str) -> bool:
        """Whether ``uri`` points into this store."""


def digest_and_size(source: IO[bytes]) -> tuple[str, int]:
    """SHA-256 and length of a seekable file (rewound afterwards)."""
    sha = hashlib.sha256()
    size = 0
    source.seek(0)
    while chunk := source.read(CHUNK):
        sha.update(chunk)
        size += len(chunk)
    source.seek(0)
    return sha.hexdigest(), size


class LocalStorage:
    """Files under a root folder; writes land atomically (temp file, then rename)."""

    def __init__(self, root: Path) -> None:
        self.root = root.resolve()

    def put(self, key: str, source: IO[bytes]) -> str:
        """Copy ``source`` to ``<root>/<key>``."""
        path = (self.root / key).resolve()
        if self.root not in path.parents:
            raise ValueError(f"artifact key {key!r} leaves the store")
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, delete=False) as tmp:
            shutil.copyfileobj(source, tmp, CHUNK)
            tmp.flush()
            os.fsync(tmp.fileno())
        Path(tmp.name).replace(path)
        return path.as_uri()

    def open(self, uri: str) -> Iterator[bytes]:
        """Read a ``file://`` URI inside the root."""
        path = self._path(uri)
        with path.open("rb") as handle:
            while chunk := handle.read(CHUNK):
                yield chunk

    def owns(self, uri: str) -> bool:
        """``file://`` URIs under the root."""
        try:
            self._path(uri)
        except ValueError:
            return False
        return True

    def _path(self, uri: str) -> Path:
        parsed = urlparse(uri)
        if parsed.scheme != "file":
            raise ValueError(f"{uri!r} is not a file:// URI")
        path = Path(unquote(parsed.path)).resolve()
        if self.root not in path.parents:
            raise ValueError(f"{uri!r} is outside the artifact folder {self.root}")
        return path


class S3Storage:
    """Objects in ``s3://bucket/prefix/...`` (AWS, MinIO, Ceph: any S3-compatible endpoint)."""

    def __init__(self, bucket: str, prefix: str, endpoint_url: str | None) -> None:
        import boto3  # only when an S3 store is configured

        self.bucket = bucket
        self.prefix = prefix.strip("/")
        self.client: Any = boto3.client("s3", endpoint_url=endpoint_url)

    def put(self, key: str, source: IO[bytes]) -> str:
        """Upload ``source`` as ``prefix/key``."""
        object_key = f"{self.prefix}/{key}" if self.prefix else key
        self.client.upload_fileobj(source, self.bucket, object_key)
        return f"s3://{self.bucket}/{object_key}"

    def open(self, uri: str) -> Iterator[bytes]:
        """Stream an object of this bucket."""
        parsed = urlparse(uri)
        if parsed.scheme != "s3" or parsed.netloc != self.bucket:
            raise ValueError(f"{uri!r} is not in s3://{self.bucket}")
        body = self.client.get_object(Bucket=self.bucket, Key=parsed.path.lstrip("/"))["Body"]
        yield from body.iter_chunks(CHUNK)

    def owns(self, uri: str) -> bool:
        """``s3://`` URIs of this bucket."""
        parsed = urlparse(uri)
        return parsed.scheme == "s3" and parsed.netloc == self.bucket


def storage_from_url(url: str, s3_endpoint_url: str | None = None) -> ArtifactStorage:
    """A folder path or ``file://`` URL → local storage; ``s3://bucket/prefix`` → S3."""
    parsed = urlparse(url)
    if parsed.scheme == "s3":
        return S3Storage(parsed.netloc, parsed.path, s3_endpoint_url)
    if parsed.scheme == "file":
        return LocalStorage(Path(unquote(parsed.path)))
    if parsed.scheme in ("", "local"):
        return LocalStorage(Path(url))
    raise ValueError(f"unsupported artifact store URL {url!r}; use a folder, file:// or s3://")
