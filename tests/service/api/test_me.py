"""``GET /api/v1/me``: the dashboard's sign-in tells user tokens from worker tokens."""

from __future__ import annotations

from typing import Any


def test_me_names_the_role_of_each_token(api: Any) -> None:
    user = api.as_user("GET", "/api/v1/me")
    assert user.status_code == 200
    assert user.json()["role"] == "user"
    worker = api.as_worker("GET", "/api/v1/me")
    assert worker.json()["role"] == "worker"
    assert "secret" not in user.text and api.user["Authorization"][7:] not in user.text
    anonymous = api.client.get("/api/v1/me")
    assert anonymous.status_code == 401
    assert anonymous.headers["content-type"].startswith("application/problem+json")
    wrong = api.client.get("/api/v1/me", headers={"Authorization": "Bearer " + "x" * 32})
    assert wrong.status_code == 401
