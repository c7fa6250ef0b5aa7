"""Artifacts: registration, uploads (idempotent, checked, limited) and streamed downloads."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

WORKER_ARTIFACTS = "/api/v1/worker/artifacts"
ARTIFACTS = "/api/v1/artifacts"
POLICY = b"\x00policy weights\xff" * 64


def _register(
    client: Any, headers: dict[str, str], key: str | None = "artifact-1", **fields: Any
) -> Any:
    body = {"kind": "policy", "filename": "policy.pt", **fields}
    extra = {"Idempotency-Key": key} if key else {}
    return client.post(WORKER_ARTIFACTS, json=body, headers={**headers, **extra})


def _upload(api: Any, artifact_id: int, content: Any) -> Any:
    return api.as_worker("PUT", f"{WORKER_ARTIFACTS}/{artifact_id}/content", content=content)


@pytest.fixture
def artifact(api: Any) -> dict[str, Any]:
    """A registered artifact with no bytes yet."""
    response = _register(api.client, api.worker, media_type="application/x-pytorch")
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


# ---- register -------------------------------------------------------------------------------


def test_registering_needs_an_idempotency_key(api: Any, problem: Any) -> None:
    problem(_register(api.client, api.worker, key=None), 422, "Idempotency-Key")
    assert api.as_user("GET", ARTIFACTS).json()["items"] == []


def test_a_registered_artifact_has_no_content_yet(
    api: Any, artifact: dict[str, Any], problem: Any
) -> None:
    assert artifact["stored"] is False
    assert artifact["uri"] is None
    assert (artifact["kind"], artifact["filename"]) == ("policy", "policy.pt")
    body = api.as_user("GET", f"{ARTIFACTS}/{artifact['id']}").json()
    assert body["stored"] is False
    problem(api.as_user("GET", f"{ARTIFACTS}/{artifact['id']}/content"), 409)


def test_a_replayed_registration_returns_the_same_artifact(
    api: Any, artifact: dict[str, Any], problem: Any
) -> None:
    again = _register(api.client, api.worker, media_type="application/x-pytorch")
    assert again.json()["id"] == artifact["id"]
    assert again.headers.get("idempotent-replayed") == "true"
    problem(_register(api.client, api.worker, filename="other.pt"), 422, "Idempotency-Key")
    assert len(api.as_user("GET", ARTIFACTS).json()["items"]) == 1


def test_bad_registrations_are_rejected(api: Any, problem: Any) -> None:
    cases = [
        ({"filename": "../escape.pt"}, "filename"),
        ({"kind": "spreadsheet"}, "kind"),
        ({"sha256": "not-a-digest"}, "sha256"),
        ({"job_id": 987654}, "job_id"),
    ]
    for fields, field in cases:
        problem(_register(api.client, api.worker, key=f"bad-{field}", **fields), 422, field)
    assert api.as_user("GET", ARTIFACTS).json()["items"] == []


def test_a_uri_outside_the_store_is_rejected(api: Any, problem: Any) -> None:
    root = Path(api.settings.resolved_artifact_url())
    for uri in (
        "file:///etc/passwd",
        (root.parent / "elsewhere.pt").as_uri(),
        f"{root.as_uri()}/../escape.pt",
        "s3://somebody-elses-bucket/policy.pt",
        "https://example.com/policy.pt",
    ):
        problem(_register(api.client, api.worker, key=uri, uri=uri), 422, "uri")
    assert api.as_user("GET", ARTIFACTS).json()["items"] == []


def test_a_uri_inside_the_store_is_stored_at_once(api: Any) -> None:
    path = Path(api.settings.resolved_artifact_url()) / "written-by-worker" / "data.npz"
    path.parent.mkdir(parents=True)
    path.write_bytes(b"transitions")
    response = _register(
        api.client, api.worker, kind="dataset", filename="data.npz", uri=path.as_uri()
    )
    assert response.status_code == 201, response.text
    artifact = response.json()
    assert artifact["stored"] is True
    content = api.as_user("GET", f"{ARTIFACTS}/{artifact['id']}/content")
    assert content.status_code == 200, content.text
    assert content.content == b"transitions"


# ---- upload and download --------------------------------------------------------------------


def test_upload_then_download(api: Any, artifact: dict[str, Any]) -> None:
    response = _upload(api, artifact["id"], POLICY)
    assert response.status_code == 200, response.text
    stored = response.json()
    assert stored["stored"] is True
    assert stored["sha256"] == hashlib.sha256(POLICY).hexdigest()
    assert stored["size_bytes"] == len(POLICY)
    assert api.as_user("GET", f"{ARTIFACTS}/{artifact['id']}").json() == stored

    content = api.as_user("GET", f"{ARTIFACTS}/{artifact['id']}/content")
    assert content.status_code == 200, content.text
    assert content.content == POLICY
    assert content.headers["content-disposition"] == 'attachment; filename="policy.pt"'
    assert content.headers["content-type"].startswith("application/x-pytorch")
    assert content.headers["etag"] == f'"{stored["sha256"]}"'
    assert int(content.headers["content-length"]) == len(POLICY)


def test_uploading_the_same_bytes_again_is_a_no_op(api: Any, artifact: dict[str, Any]) -> None:
    first = _upload(api, artifact["id"], POLICY)
    second = _upload(api, artifact["id"], POLICY)
    assert (first.status_code, second.status_code) == (200, 200), second.text
    assert second.json() == first.json()


def test_uploading_other_bytes_after_the_first_conflicts(
    api: Any, artifact: dict[str, Any], problem: Any
) -> None:
    assert _upload(api, artifact["id"], POLICY).status_code == 200
    problem(_upload(api, artifact["id"], b"something else"), 409)
    content = api.as_user("GET", f"{ARTIFACTS}/{artifact['id']}/content")
    assert content.content == POLICY


def test_bytes_must_match_a_registered_sha256(api: Any, problem: Any) -> None:
    digest = hashlib.sha256(POLICY).hexdigest()
    artifact = _register(api.client, api.worker, sha256=digest, size_bytes=len(POLICY)).json()
    problem(_upload(api, artifact["id"], b"tampered"), 422)
    assert api.as_user("GET", f"{ARTIFACTS}/{artifact['id']}").json()["stored"] is False
    response = _upload(api, artifact["id"], POLICY)
    assert response.status_code == 200, response.text
    assert response.json()["sha256"] == digest


def test_an_empty_upload_is_stored(api: Any, artifact: dict[str, Any]) -> None:
    response = _upload(api, artifact["id"], b"")
    assert response.status_code == 200, response.text
    assert response.json()["size_bytes"] == 0
    assert api.as_user("GET", f"{ARTIFACTS}/{artifact['id']}/content").content == b""


def test_an_upload_to_an_unknown_artifact_is_404(api: Any, problem: Any) -> None:
    problem(_upload(api, 987654, b"x"), 404)
    problem(api.as_user("GET", f"{ARTIFACTS}/987654"), 404)


def test_users_cannot_upload(api: Any, artifact: dict[str, Any], problem: Any) -> None:
    response = api.as_user("PUT", f"{WORKER_ARTIFACTS}/{artifact['id']}/content", content=b"x")
    problem(response, 403)


def test_artifacts_are_listed_by_job(
    api: Any, ip_task: dict[str, Any], artifact: dict[str, Any]
) -> None:
    job_id = ip_task["probe_job_id"]
    of_job = _register(api.client, api.worker, key="of-job", job_id=job_id).json()
    listed = api.as_user("GET", ARTIFACTS, params={"job_id": job_id}).json()
    assert [a["id"] for a in listed["items"]] == [of_job["id"]]
    everything = api.as_user("GET", ARTIFACTS).json()
    assert [a["id"] for a in everything["items"]] == [artifact["id"], of_job["id"]]


# ---- the size limit -------------------------------------------------------------------------


@pytest.fixture
def small_store(api_with: Any) -> tuple[Any, dict[str, str]]:
    """An app that takes artifacts of at most 2 KiB, and its worker token's header."""
    small = api_with(max_artifact_bytes=2048)
    return small.client, small.worker


def test_an_upload_over_max_artifact_bytes_is_413(
    small_store: tuple[TestClient, dict[str, str]], problem: Any
) -> None:
    client, headers = small_store
    artifact = _register(client, headers).json()
    url = f"{WORKER_ARTIFACTS}/{artifact['id']}/content"
    problem(client.put(url, content=b"x" * 2049, headers=headers), 413)
    assert client.get(f"{ARTIFACTS}/{artifact['id']}", headers=headers).json()["stored"] is False
    response = client.put(url, content=b"x" * 2048, headers=headers)
    assert response.status_code == 200, response.text
    assert response.json()["size_bytes"] == 2048


def test_a_chunked_upload_over_max_artifact_bytes_is_413(
    small_store: tuple[TestClient, dict[str, str]], problem: Any
) -> None:
    client, headers = small_store
    artifact = _register(client, headers).json()

    def chunks() -> Iterator[bytes]:
        for _ in range(5):
            yield b"y" * 1000

    url = f"{WORKER_ARTIFACTS}/{artifact['id']}/content"
    problem(client.put(url, content=chunks(), headers=headers), 413)
    assert client.get(f"{ARTIFACTS}/{artifact['id']}", headers=headers).json()["stored"] is False
