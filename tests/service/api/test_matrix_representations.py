"""Similarity-matrix reads: content ETags, 304 revalidation, and the heatmap's size cap."""

from __future__ import annotations

from typing import Any

import pytest

API = "/api/v1"
MATRICES = f"{API}/similarity-matrices"


@pytest.fixture
def matrix(api: Any, fake_worker: Any, ip_task: dict[str, Any]) -> dict[str, Any]:
    """The 2×3 matrix of a running two-step sequence: its id, entry ids and sequence id."""
    response = api.as_user(
        "POST", f"{API}/sequences", json={"name": "etags", "tasks": [ip_task["id"]] * 2}
    )
    assert response.status_code == 202, response.text
    sequence = response.json()
    fake_worker.start(sequence["job_id"])
    entries = []
    for i in range(3):
        response = fake_worker.entry(sequence["knowledge_base_id"], ip_task["id"], f"entry-{i}")
        assert response.status_code == 201, response.text
        entries.append(response.json()["id"])
    scored = {"id": sequence["similarity_matrix_id"], "entries": entries, "sequence": sequence}
    for index in range(2):
        _put_row(fake_worker, scored, index, {e: 0.1 * (index + j) for j, e in enumerate(entries)})
    return scored


def _put_row(
    fake_worker: Any, matrix: dict[str, Any], index: int, values: dict[int, float]
) -> None:
    """Row ``index``, written as the similarity of step ``index`` of the matrix's sequence."""
    similarity = {str(k): v for k, v in values.items()}
    response = fake_worker.step(matrix["sequence"]["id"], index, similarity=similarity)
    assert response.status_code == 200, response.text


def _get(api: Any, matrix_id: int, fmt: str, **headers: str) -> Any:
    return api.as_user("GET", f"{MATRICES}/{matrix_id}", params={"format": fmt}, headers=headers)


@pytest.mark.parametrize("fmt", ["json", "csv", "png"])
def test_each_representation_has_a_content_etag(api: Any, matrix: dict[str, Any], fmt: str) -> None:
    first = _get(api, matrix["id"], fmt)
    assert first.status_code == 200, first.text
    etag = first.headers["etag"]
    assert etag.startswith('"') and etag.endswith('"')
    assert first.headers["cache-control"] == "private, no-cache"
    assert "accept" in first.headers["vary"].lower()
    again = _get(api, matrix["id"], fmt)
    assert again.headers["etag"] == etag
    assert again.content == first.content


def test_the_representations_have_different_etags(api: Any, matrix: dict[str, Any]) -> None:
    etags = {_get(api, matrix["id"], fmt).headers["etag"] for fmt in ("json", "csv", "png")}
    assert len(etags) == 3


@pytest.mark.parametrize("fmt", ["json", "csv", "png"])
def test_if_none_match_with_the_etag_is_304(api: Any, matrix: dict[str, Any], fmt: str) -> None:
    etag = _get(api, matrix["id"], fmt).headers["etag"]
    for header in (etag, f"W/{etag}", f'"other", {etag}', "*"):
        response = _get(api, matrix["id"], fmt, **{"If-None-Match": header})
        assert response.status_code == 304, (header, response.text)
        assert response.content == b""
        assert response.headers["etag"] == etag
    stale = _get(api, matrix["id"], fmt, **{"If-None-Match": '"stale"'})
    assert stale.status_code == 200


@pytest.mark.parametrize("fmt", ["json", "csv", "png"])
def test_a_changed_matrix_has_a_new_etag(
    api: Any, fake_worker: Any, matrix: dict[str, Any], fmt: str
) -> None:
    before = _get(api, matrix["id"], fmt)
    _put_row(fake_worker, matrix, 1, {matrix["entries"][0]: 0.99})
    after = _get(api, matrix["id"], fmt, **{"If-None-Match": before.headers["etag"]})
    assert after.status_code == 200
    assert after.headers["etag"] != before.headers["etag"]
    assert after.content != before.content


def test_a_png_of_an_unknown_matrix_is_404(api: Any, problem: Any) -> None:
    problem(api.as_user("GET", f"{MATRICES}/987654", params={"format": "png"}), 404)


def test_a_png_beyond_the_size_cap_is_refused_with_the_alternatives(
    api: Any, matrix: dict[str, Any], problem: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("service.render.MAX_PNG_SIDE", 2)  # the matrix is 2×3
    body = problem(_get(api, matrix["id"], "png"), 422, "format")
    assert "2×3" in body["detail"]
    assert f"{MATRICES}/{matrix['id']}?format=json" in body["detail"]
    by_accept = api.as_user("GET", f"{MATRICES}/{matrix['id']}", headers={"Accept": "image/png"})
    problem(by_accept, 422, "Accept")
    assert _get(api, matrix["id"], "json").status_code == 200
    assert _get(api, matrix["id"], "csv").status_code == 200


def test_the_size_cap_is_in_the_openapi_document(api: Any) -> None:
    from service.render import MAX_PNG_SIDE

    operation = api.client.get("/openapi.json").json()["paths"][f"{MATRICES}/{{matrix_id}}"]
    assert f"{MAX_PNG_SIDE}×{MAX_PNG_SIDE}" in operation["get"]["description"]
    assert "304" in operation["get"]["responses"]
