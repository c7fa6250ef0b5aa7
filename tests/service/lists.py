"""Reading list endpoints in the service tests: every id, or every page by ``next_cursor``."""

from __future__ import annotations

from typing import Any

API = "/api/v1"
RESOURCES = ("/tasks", "/jobs", "/sequences", "/knowledge-bases", "/similarity-matrices")


def ids(api: Any, path: str, **params: Any) -> list[int]:
    """Every id of a list endpoint (one page of 500 is enough for these tests)."""
    response = api.as_user("GET", f"{API}{path}", params={"limit": 500, **params})
    assert response.status_code == 200, response.text
    assert response.json()["next_cursor"] is None
    return [item["id"] for item in response.json()["items"]]


def snapshot(api: Any, resources: tuple[str, ...] = RESOURCES) -> dict[str, list[int]]:
    """The ids of everything a bad request could have created."""
    return {path: ids(api, path) for path in resources}


def walk(api: Any, path: str, limit: int, **params: Any) -> tuple[list[int], int]:
    """Follow ``next_cursor`` to the end; the ids seen and the number of pages."""
    seen: list[int] = []
    cursor, pages = None, 0
    while True:
        query = {"limit": limit, **params, **({"cursor": cursor} if cursor else {})}
        response = api.as_user("GET", f"{API}{path}", params=query)
        assert response.status_code == 200, response.text
        body = response.json()
        pages += 1
        seen.extend(item["id"] for item in body["items"])
        cursor = body["next_cursor"]
        if cursor is None:
            assert len(body["items"]) <= limit
            return seen, pages
        assert len(body["items"]) == limit
        assert pages < 100, "pagination does not end"
