"""Artifact file names, media types and downloads that cannot break a response (issue #13).

Every bad name is a 422 at registration that stores nothing; every stored one downloads as a
well-formed attachment; a ``uri`` with nothing readable behind it is a 404 or 409 before the
response starts, never a 200 with a truncated body.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import pytest

WORKER_ARTIFACTS = "/api/v1/worker/artifacts"
ARTIFACTS = "/api/v1/artifacts"
DISPOSITION = re.compile(
    r'attachment; filename="[ !#$&-\[\]-~]*"'  # quotable ASCII only
    r"; filename\*=UTF-8''[A-Za-z0-9!#$&+^`|~%._-]+"  # RFC 8187 attr-chars and %XX only
)


def _register(api: Any, key: str, **fields: Any) -> Any:
    body = {"kind": "figure", "filename": "figure.png", **fields}
    return api.as_worker("POST", WORKER_ARTIFACTS, json=body, headers={"Idempotency-Key": key})


def _stored(api: Any, key: str, content: bytes = b"<b>bytes</b>", **fields: Any) -> int:
    """Register and upload an artifact; its id."""
    response = _register(api, key, **fields)
    assert response.status_code == 201, response.text
    artifact_id: int = response.json()["id"]
    upload = api.as_worker("PUT", f"{WORKER_ARTIFACTS}/{artifact_id}/content", content=content)
    assert upload.status_code == 200, upload.text
    return artifact_id


def _download(api: Any, artifact_id: int) -> Any:
    return api.as_user("GET", f"{ARTIFACTS}/{artifact_id}/content")


def _filename_star(disposition: str) -> str:
    """The exact name an RFC 6266 client reads from ``filename*=UTF-8''...``."""
    encoded = disposition.split("filename*=UTF-8''", 1)[1]
    return unquote(encoded, errors="strict")


# ---- names at registration ------------------------------------------------------------------


@pytest.mark.parametrize(
    "filename",
    [
        "a\r\nSet-Cookie: x=1",  # CR/LF: a dropped connection, or header injection
        "line\nbreak.png",
        "nul\x00.png",
        "tab\there.png",
        "bidi\u202egnp.exe",  # a right-to-left override hides the real extension
        "sep\u2028.png",
        "..",
        ".",
        "a..b.png",
        "back\\slash.png",
        "dir/file.png",
        "图" * 86,  # 258 bytes of UTF-8: over a file system's 255
    ],
)
def test_a_bad_file_name_is_422_and_stores_nothing(api: Any, problem: Any, filename: str) -> None:
    problem(_register(api, "bad-name", filename=filename), 422, "filename")
    assert api.as_user("GET", ARTIFACTS).json()["items"] == []


@pytest.mark.parametrize(
    "media_type",
    ["text/html\r\nSet-Cookie: x=1", "not a type", "text/plain; charset=ü", "image/", ""],
)
def test_a_bad_media_type_is_422_and_stores_nothing(
    api: Any, problem: Any, media_type: str
) -> None:
    problem(_register(api, "bad-type", media_type=media_type), 422, "media_type")
    assert api.as_user("GET", ARTIFACTS).json()["items"] == []


def test_a_media_type_with_parameters_is_accepted(api: Any) -> None:
    response = _register(api, "typed", media_type='text/csv; charset=utf-8; header="present"')
    assert response.status_code == 201, response.text


# ---- names in downloads ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("filename", "fallback"),
    [
        ("图.png", "_.png"),
        ("café résumé.pdf", "cafe resume.pdf"),
        ('";x="y.png', "_;x=_y.png"),
        ("50%.csv", "50_.csv"),
        ("🙂 smile.png", "_ smile.png"),
    ],
)
def test_any_valid_name_downloads_with_an_rfc_6266_disposition(
    api: Any, filename: str, fallback: str
) -> None:
    artifact_id = _stored(api, "named", filename=filename)
    response = _download(api, artifact_id)
    assert response.status_code == 200, response.text
    assert response.content == b"<b>bytes</b>"
    disposition = response.headers["content-disposition"]
    # exactly two parameters: nothing breaks out of the quoted fallback or the encoded name
    assert DISPOSITION.fullmatch(disposition), disposition
    assert disposition.startswith(f'attachment; filename="{fallback}"; ')
    assert _filename_star(disposition) == filename


def test_a_plain_ascii_name_needs_no_filename_star(api: Any) -> None:
    response = _download(api, _stored(api, "plain", filename="policy v2.pt"))
    assert response.headers["content-disposition"] == 'attachment; filename="policy v2.pt"'


def test_downloads_are_never_sniffed_or_rendered(api: Any) -> None:
    artifact_id = _stored(api, "html", content=b"<script>alert(1)</script>", media_type="text/html")
    response = _download(api, artifact_id)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/html")
    assert response.headers["x-content-type-options"] == "nosniff"
    assert response.headers["content-disposition"].startswith("attachment;")
    assert "sandbox" in response.headers["content-security-policy"]


def test_a_name_registered_before_the_rules_cannot_break_anything(api: Any, problem: Any) -> None:
    from service.db.models import Artifact

    response = _register(api, "legacy")
    artifact_id = response.json()["id"]
    with api.app.state.sessions.write() as session, session.begin():
        legacy = session.get(Artifact, artifact_id)
        legacy.filename, legacy.media_type = "..", "text/html\r\nX-Evil: 1"
    upload = api.as_worker("PUT", f"{WORKER_ARTIFACTS}/{artifact_id}/content", content=b"x")
    problem(upload, 409)
    root = Path(api.settings.resolved_artifact_url())
    with api.app.state.sessions.write() as session, session.begin():
        legacy = session.get(Artifact, artifact_id)
        path = root / str(artifact_id) / "legacy"
        path.parent.mkdir(parents=True)
        path.write_bytes(b"old bytes")
        legacy.uri = path.as_uri()
        legacy.filename = "a\r\nX-Evil: 1"
    response = _download(api, artifact_id)
    assert response.status_code == 200, response.text
    assert response.content == b"old bytes"
    assert "x-evil" not in response.headers
    assert response.headers["content-type"] == "application/octet-stream"
    assert _filename_star(response.headers["content-disposition"]) == "a\r\nX-Evil: 1"


# ---- what a uri points at -------------------------------------------------------------------


def _with_uri(api: Any, key: str, path: Path, **fields: Any) -> int:
    response = _register(api, key, uri=path.as_uri(), **fields)
    assert response.status_code == 201, response.text
    artifact_id: int = response.json()["id"]
    return artifact_id


def test_a_uri_with_no_file_behind_it_is_404_not_a_truncated_200(api: Any, problem: Any) -> None:
    missing = Path(api.settings.resolved_artifact_url()) / "by-worker" / "gone.npz"
    artifact_id = _with_uri(api, "missing", missing, size_bytes=1000)
    problem(_download(api, artifact_id), 404)


def test_a_uri_naming_a_folder_is_409_not_a_truncated_200(api: Any, problem: Any) -> None:
    folder = Path(api.settings.resolved_artifact_url()) / "by-worker" / "a-folder"
    folder.mkdir(parents=True)
    artifact_id = _with_uri(api, "folder", folder, size_bytes=1000)
    problem(_download(api, artifact_id), 409)


def test_the_length_sent_is_the_file_s_not_the_registered_one(api: Any) -> None:
    path = Path(api.settings.resolved_artifact_url()) / "by-worker" / "data.npz"
    path.parent.mkdir(parents=True)
    path.write_bytes(b"twelve bytes")
    artifact_id = _with_uri(api, "wrong-size", path, size_bytes=1000)
    response = _download(api, artifact_id)
    assert response.status_code == 200, response.text
    assert response.content == b"twelve bytes"
    assert response.headers["content-length"] == "12"
