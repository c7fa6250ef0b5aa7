"""Where artifact bytes live: a local folder (embedded default) or an S3-compatible bucket.

The database keeps only each artifact's URI and metadata. ``file://`` URIs point into the
local folder; ``s3://bucket/key`` URIs into a bucket (boto3 is imported only when one is
configured, so the embedded default needs no S3 client).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol
from urllib.parse import unquote, urlparse

from service.datadir import private_dir

CHUNK = 1024 * 1024


class ContentUnavailableError(Exception):
    """The bytes behind a URI cannot be read (raised before any byte is sent)."""


class ContentMissingError(ContentUnavailableError):
    """Nothing is stored at the URI (deleted, or never written)."""


class NotAFileError(ContentUnavailableError):
    """The URI names a folder (or another non-file), not a file."""


@dataclass(frozen=True)
class Content:
    """An opened artifact: its length in bytes, and its bytes in chunks."""

    size: int
    chunks: Iterator[bytes]


class ArtifactStorage(Protocol):
    """Bytes by key in, URIs out."""

    def put(self, key: str, source: IO[bytes]) -> str:
        """Store ``source`` (read to its end) under ``key``; its URI."""

    def open(self, uri: str) -> Content:
        """Open the bytes behind ``uri`` now, so a missing object fails before a response.

        Raises:
            ContentMissingError: nothing is stored at ``uri``.
            NotAFileError: ``uri`` names a folder or another non-file.
            ValueError: ``uri`` is not in this store.
        """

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
    """Files under a root folder; writes land atomically (temp file, then rename).

    Folders it creates are mode 0700; files are 0600 (``tempfile``'s mode).
    """

    def __init__(self, root: Path) -> None:
        self.root = root.resolve()

    def put(self, key: str, source: IO[bytes]) -> str:
        """Copy ``source`` to ``<root>/<key>``."""
        path = (self.root / key).resolve()
        if self.root not in path.parents:
            raise ValueError(f"artifact key {key!r} leaves the store")
        private_dir(path.parent)
        with tempfile.NamedTemporaryFile(dir=path.parent, delete=False) as tmp:
            shutil.copyfileobj(source, tmp, CHUNK)
            tmp.flush()
            os.fsync(tmp.fileno())
        Path(tmp.name).replace(path)
        return path.as_uri()

    def open(self, uri: str) -> Content:
        """Open a regular file inside the root (``O_NONBLOCK``: a FIFO cannot hang us)."""
        path = self._path(uri)
        try:
            fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        except FileNotFoundError as exc:
            raise ContentMissingError(f"{uri} does not exist") from exc
        except IsADirectoryError as exc:
            raise NotAFileError(f"{uri} is a folder, not a file") from exc
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            os.close(fd)
            raise NotAFileError(f"{uri} is not a regular file")
        return Content(info.st_size, _read(os.fdopen(fd, "rb"), info.st_size))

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


def _read(handle: IO[bytes], size: int) -> Iterator[bytes]:
    """At most ``size`` bytes of ``handle`` in chunks (never more than ``Content-Length``)."""
    with handle:
        left = size
        while left > 0 and (chunk := handle.read(min(CHUNK, left))):
            left -= len(chunk)
            yield chunk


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

    def open(self, uri: str) -> Content:
        """Start reading an object of this bucket (``GET`` sent now, body streamed later)."""
        parsed = urlparse(uri)
        if parsed.scheme != "s3" or parsed.netloc != self.bucket:
            raise ValueError(f"{uri!r} is not in s3://{self.bucket}")
        try:
            found = self.client.get_object(Bucket=self.bucket, Key=parsed.path.lstrip("/"))
        except self.client.exceptions.NoSuchKey as exc:
            raise ContentMissingError(f"{uri} does not exist") from exc
        return Content(int(found["ContentLength"]), found["Body"].iter_chunks(CHUNK))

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
