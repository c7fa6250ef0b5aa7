"""Tokens, roles and error documents over HTTP on both backends.

Every error is ``application/problem+json`` (the ``problem`` fixture checks that, and that no
stack trace leaks); bad input changes nothing.
"""

import base64
import json
from typing import Any

import pytest

from tests.service.lists import ids, snapshot

API = "/api/v1"


@pytest.fixture
def world(api: Any, fake_worker: Any, ip_task: dict) -> dict[str, Any]:
    """One of everything: a task, a knowledge base with an entry, a sequence, a job, a run..."""
    kb = api.as_user("POST", f"{API}/knowledge-bases", json={"name": "kb"}).json()
    entry = fake_worker.entry(kb["id"], ip_task["id"], "world-entry").json()
    sequence = api.as_user(
        "POST",
        f"{API}/sequences",
        json={"name": "s", "knowledge_base_id": kb["id"], "tasks": [ip_task["id"]]},
    ).json()
    train = api.as_user("POST", f"{API}/jobs", json={"kind": "train", "task_id": ip_task["id"]})
    job = train.json()
    fake_worker.start(job["id"])
    run_id = fake_worker.run(job["id"], name="train", seed=0)
    fake_worker.metrics(run_id, "episode_return", [0, 1], [0.5, 1.5])
    artifact = api.as_worker(
        "POST",
        f"{API}/worker/artifacts",
        json={"kind": "policy", "filename": "p.pt"},
        headers={"Idempotency-Key": "world-artifact"},
    ).json()
    return {
        "task": ip_task,
        "kb": kb,
        "entry": entry,
        "sequence": sequence,
        "job": job,
        "run_id": run_id,
        "artifact": artifact,
    }


def read_urls(world: dict[str, Any]) -> list[str]:
    kb_id = world["kb"]["id"]
    return [
        f"{API}/tasks",
        f"{API}/tasks/{world['task']['id']}",
        f"{API}/knowledge-bases",
        f"{API}/knowledge-bases/{kb_id}",
        f"{API}/knowledge-bases/{kb_id}/entries",
        f"{API}/knowledge-bases/{kb_id}/entries/{world['entry']['id']}",
        f"{API}/sequences",
        f"{API}/sequences/{world['sequence']['id']}",
        f"{API}/jobs",
        f"{API}/jobs/{world['job']['id']}",
        f"{API}/runs",
        f"{API}/runs/{world['run_id']}",
        f"{API}/runs/{world['run_id']}/metrics?key=episode_return",
        f"{API}/similarity-matrices",
        f"{API}/similarity-matrices/{world['sequence']['similarity_matrix_id']}",
        f"{API}/artifacts",
        f"{API}/artifacts/{world['artifact']['id']}",
    ]


LIST_PATHS = (
    "/tasks",
    "/knowledge-bases",
    "/sequences",
    "/jobs",
    "/runs",
    "/similarity-matrices",
    "/artifacts",
)


def test_health_routes_need_no_token(api: Any) -> None:
    live = api.client.get("/livez")
    assert live.status_code == 200 and live.json() == {"status": "ok"}
    ready = api.client.get("/readyz")
    assert ready.status_code == 200
    assert ready.json() == {"status": "ready", "database": "ok", "broker": "ok"}
    metrics = api.client.get("/metrics")
    assert metrics.status_code == 200
    assert metrics.headers["content-type"].startswith("text/plain")
    assert "simknot_http_requests" in metrics.text
    spec = api.client.get("/openapi.json")
    assert spec.status_code == 200 and f"{API}/tasks" in spec.json()["paths"]


def test_no_token_is_401_with_a_bearer_challenge(api: Any, problem: Any) -> None:
    before = snapshot(api)
    requests = [
        ("GET", f"{API}/tasks", None),
        ("GET", f"{API}/jobs/1", None),
        ("POST", f"{API}/tasks", {"name": "t", "env_id": "CartPole-v1"}),
        ("POST", f"{API}/knowledge-bases", {"name": "kb"}),
        ("DELETE", f"{API}/tasks/1", None),
        ("POST", f"{API}/worker/jobs/1/start", {"worker": "w"}),
    ]
    for method, url, body in requests:
        response = api.client.request(method, url, json=body)
        problem(response, 401)
        assert response.headers["www-authenticate"] == "Bearer", url
    for header in ("Basic dXNlcjpwYXNz", "Bearer", "Bearer ", "Token abc"):
        response = api.client.get(f"{API}/tasks", headers={"Authorization": header})
        problem(response, 401)
        assert response.headers["www-authenticate"] == "Bearer"
    assert snapshot(api) == before


def test_wrong_token_is_401(api: Any, problem: Any) -> None:
    before = snapshot(api)
    wrong = {"Authorization": "Bearer skt_not-a-token-this-service-made"}
    response = api.client.get(f"{API}/tasks", headers=wrong)
    problem(response, 401)
    assert response.headers["www-authenticate"] == "Bearer"
    body = {"name": "t", "env_id": "CartPole-v1"}
    problem(api.client.post(f"{API}/tasks", json=body, headers=wrong), 401)
    user_secret = api.user["Authorization"].removeprefix("Bearer ")
    problem(
        api.client.get(f"{API}/tasks", headers={"Authorization": f"Bearer {user_secret}x"}), 401
    )
    assert snapshot(api) == before


def test_worker_token_cannot_do_user_writes(api: Any, world: dict, problem: Any) -> None:
    task_id, kb_id = world["task"]["id"], world["kb"]["id"]
    sequence_id, job_id = world["sequence"]["id"], world["job"]["id"]
    writes = [
        ("POST", f"{API}/tasks", {"name": "t", "env_id": "CartPole-v1"}),
        ("DELETE", f"{API}/tasks/{task_id}", None),
        ("POST", f"{API}/knowledge-bases", {"name": "kb"}),
        ("DELETE", f"{API}/knowledge-bases/{kb_id}", None),
        ("DELETE", f"{API}/knowledge-bases/{kb_id}/entries/{world['entry']['id']}", None),
        ("POST", f"{API}/sequences", {"name": "s", "tasks": [task_id]}),
        ("POST", f"{API}/sequences/{sequence_id}/cancel", None),
        ("DELETE", f"{API}/sequences/{sequence_id}", None),
        ("POST", f"{API}/jobs", {"kind": "probe", "task_id": task_id}),
        ("POST", f"{API}/jobs/{job_id}/cancel", None),
    ]
    before = snapshot(api)
    for method, url, body in writes:
        problem(api.as_worker(method, url, json=body), 403)
    assert snapshot(api) == before
    assert api.as_user("GET", f"{API}/jobs/{job_id}").json()["status"] == "running"
    assert api.as_user("GET", f"{API}/sequences/{sequence_id}").json()["status"] == "queued"
    entries = api.as_user("GET", f"{API}/knowledge-bases/{kb_id}/entries").json()["items"]
    assert [e["id"] for e in entries] == [world["entry"]["id"]]


def test_user_token_cannot_use_worker_endpoints(api: Any, world: dict, problem: Any) -> None:
    job_id, run_id = world["job"]["id"], world["run_id"]
    probe_id = world["task"]["probe_job_id"]
    key = {"Idempotency-Key": "user-tries"}
    requests = [
        ("POST", f"{API}/worker/jobs/{probe_id}/start", {"worker": "w"}, {}),
        ("POST", f"{API}/worker/jobs/{job_id}/heartbeat", {"worker": "fake-worker-1"}, {}),
        ("POST", f"{API}/worker/jobs/{job_id}/succeed", {"result": {}}, {}),
        ("POST", f"{API}/worker/jobs/{job_id}/fail", {"error": "x"}, {}),
        ("POST", f"{API}/worker/jobs", {"kind": "align", "parent_id": job_id}, key),
        ("POST", f"{API}/worker/runs", {"job_id": job_id, "name": "x", "seed": 1}, {}),
        (
            "POST",
            f"{API}/worker/runs/{run_id}/metrics",
            {"series": [{"key": "k", "steps": [5], "values": [1.0]}]},
            {},
        ),
        ("POST", f"{API}/worker/artifacts", {"kind": "policy", "filename": "q.pt"}, key),
        (
            "POST",
            f"{API}/worker/knowledge-bases/{world['kb']['id']}/entries",
            {"task_id": world["task"]["id"], "n_transitions": 1},
            key,
        ),
        (
            "PATCH",
            f"{API}/worker/sequences/{world['sequence']['id']}/steps/0",
            {"status": "running"},
            {},
        ),
    ]
    before = snapshot(api)
    for method, url, body, headers in requests:
        problem(api.as_user(method, url, json=body, headers=headers), 403)
    upload = api.as_user(
        "PUT", f"{API}/worker/artifacts/{world['artifact']['id']}/content", content=b"bytes"
    )
    problem(upload, 403)
    assert snapshot(api) == before
    assert ids(api, "/runs") == [run_id]
    assert ids(api, "/artifacts") == [world["artifact"]["id"]]
    job = api.as_user("GET", f"{API}/jobs/{job_id}").json()
    assert (job["status"], job["result"]) == ("running", None)
    assert api.as_user("GET", f"{API}/jobs/{probe_id}").json()["status"] == "queued"
    assert (
        api.as_user("GET", f"{API}/artifacts/{world['artifact']['id']}").json()["stored"] is False
    )


def test_both_tokens_can_read(api: Any, world: dict) -> None:
    for url in read_urls(world):
        as_user = api.as_user("GET", url)
        as_worker = api.as_worker("GET", url)
        assert as_user.status_code == 200, (url, as_user.text)
        assert as_worker.status_code == 200, (url, as_worker.text)
        assert _at_rest(as_user.json()) == _at_rest(as_worker.json()), url


def _at_rest(body: Any) -> Any:
    """A body without ``heartbeat_age_seconds``, which grows between two reads."""
    if isinstance(body, dict):
        return {k: _at_rest(v) for k, v in body.items() if k != "heartbeat_age_seconds"}
    if isinstance(body, list):
        return [_at_rest(v) for v in body]
    return body


def test_unknown_ids_are_404(api: Any, world: dict, problem: Any) -> None:
    kb_id = world["kb"]["id"]
    urls = [
        ("GET", f"{API}/tasks/9999"),
        ("DELETE", f"{API}/tasks/9999"),
        ("GET", f"{API}/knowledge-bases/9999"),
        ("DELETE", f"{API}/knowledge-bases/9999"),
        ("GET", f"{API}/knowledge-bases/9999/entries"),
        ("GET", f"{API}/knowledge-bases/{kb_id}/entries/9999"),
        ("DELETE", f"{API}/knowledge-bases/{kb_id}/entries/9999"),
        ("GET", f"{API}/sequences/9999"),
        ("POST", f"{API}/sequences/9999/cancel"),
        ("DELETE", f"{API}/sequences/9999"),
        ("GET", f"{API}/jobs/9999"),
        ("POST", f"{API}/jobs/9999/cancel"),
        ("GET", f"{API}/runs/9999"),
        ("GET", f"{API}/runs/9999/metrics"),
        ("GET", f"{API}/runs/{world['run_id']}/metrics?key=no_such_key"),
        ("GET", f"{API}/similarity-matrices/9999"),
        ("GET", f"{API}/artifacts/9999"),
        ("GET", f"{API}/artifacts/9999/content"),
    ]
    before = snapshot(api)
    for method, url in urls:
        body = problem(api.as_user(method, url), 404)
        assert "9999" in body["detail"] or "no_such_key" in body["detail"], (url, body)
    assert snapshot(api) == before


def test_unknown_paths_are_404_problem_json_never_html(api: Any, problem: Any) -> None:
    html = {"Accept": "text/html,application/xhtml+xml"}
    # ("/" redirects to the dashboard: tests/service/ui/test_routes.py)
    for url in (f"{API}/nothing-here", f"{API}/tasks/1/nothing", "/api/v2/tasks", "/nope"):
        for response in (api.as_user("GET", url, headers=html), api.client.get(url)):
            body = problem(response, 404)
            assert "<html" not in response.text.lower()
            assert body["instance"] == url


def test_unacceptable_media_type_is_406_problem_json(api: Any, world: dict, problem: Any) -> None:
    url = f"{API}/similarity-matrices/{world['sequence']['similarity_matrix_id']}"
    problem(api.as_user("GET", url, headers={"Accept": "text/html"}), 406)
    assert api.as_user("GET", url, headers={"Accept": "text/csv"}).status_code == 200


def test_wrong_method_is_405(api: Any, problem: Any) -> None:
    requests = [
        ("PUT", f"{API}/tasks"),
        ("PATCH", f"{API}/tasks/1"),
        ("DELETE", f"{API}/jobs/1"),
        ("GET", f"{API}/jobs/1/cancel"),
        ("PUT", f"{API}/sequences/1"),
        ("DELETE", f"{API}/tasks"),
        ("POST", f"{API}/runs"),
        ("POST", "/livez"),
    ]
    for method, url in requests:
        body = problem(api.as_user(method, url), 405)
        assert body["title"] == "Method Not Allowed"


def test_405_names_the_allowed_methods(api: Any) -> None:
    # RFC 9110 section 15.5.6: a 405 response MUST carry an Allow header
    response = api.as_user("DELETE", f"{API}/jobs/1")
    assert response.status_code == 405
    assert response.headers.get("allow") == "GET"
    response = api.as_user("PUT", f"{API}/tasks")
    assert response.status_code == 405
    assert set(response.headers.get("allow", "").replace(" ", "").split(",")) == {"GET", "POST"}


def test_conflicts_are_409(api: Any, world: dict, fake_worker: Any, problem: Any) -> None:
    task_id, kb_id = world["task"]["id"], world["kb"]["id"]
    sequence_id, job_id = world["sequence"]["id"], world["job"]["id"]
    conflicts = [
        ("DELETE", f"{API}/tasks/{task_id}"),  # used by an entry and a sequence
        ("DELETE", f"{API}/knowledge-bases/{kb_id}"),  # a sequence belongs to it
        ("DELETE", f"{API}/knowledge-bases/{kb_id}/entries/{world['entry']['id']}"),  # in use
        ("DELETE", f"{API}/sequences/{sequence_id}"),  # not finished
        ("GET", f"{API}/artifacts/{world['artifact']['id']}/content"),  # no bytes yet
    ]
    before = snapshot(api)
    for method, url in conflicts:
        problem(api.as_user(method, url), 409)
    problem(
        api.as_worker("POST", f"{API}/worker/jobs/{job_id}/start", json={"worker": "other"}), 409
    )
    problem(fake_worker.heartbeat(world["task"]["probe_job_id"]), 409)  # not running
    assert fake_worker.succeed(job_id, {"ok": 1}).status_code == 200
    problem(api.as_user("POST", f"{API}/jobs/{job_id}/cancel"), 409)
    problem(fake_worker.succeed(job_id, {"ok": 2}), 409)
    problem(fake_worker.fail(job_id, "late"), 409)
    problem(fake_worker.metrics(world["run_id"], "episode_return", [2], [1.0]), 409)
    problem(fake_worker.step(sequence_id, 0, status="running"), 409)  # sequence not running
    assert snapshot(api) == before
    assert api.as_user("GET", f"{API}/jobs/{job_id}").json()["result"] == {"ok": 1}


def test_body_over_the_default_limit_is_413(api: Any, problem: Any) -> None:
    assert api.settings.max_body_bytes == 16 * 1024 * 1024
    before = snapshot(api)
    padding = "x" * (16 * 1024 * 1024)
    body = json.dumps({"name": "t", "env_id": "CartPole-v1", "env_kwargs": {"pad": padding}})
    response = api.as_user(
        "POST", f"{API}/tasks", content=body.encode(), headers={"Content-Type": "application/json"}
    )
    problem(response, 413)
    assert snapshot(api) == before


@pytest.fixture
def small_api(api_with: Any) -> Any:
    """An app whose JSON bodies may be 2,048 bytes at most; (client, user headers)."""
    small = api_with(max_body_bytes=2048)
    return small.client, small.user


def _task_body(size: int) -> bytes:
    """A task registration of exactly ``size`` bytes (valid while the name fits in 200)."""
    empty = json.dumps({"name": "", "env_id": "CartPole-v1"})
    body = json.dumps({"name": "n" * (size - len(empty)), "env_id": "CartPole-v1"}).encode()
    assert len(body) == size
    return body


def test_body_over_a_configured_limit_is_413(small_api: Any, problem: Any) -> None:
    client, user = small_api
    headers = {**user, "Content-Type": "application/json"}
    too_big = client.post(f"{API}/tasks", content=_task_body(2049), headers=headers)
    body = problem(too_big, 413)
    assert "2048" in body["detail"]
    assert client.get(f"{API}/tasks", headers=user).json()["items"] == []

    # a body at the limit is read (and here refused for its 200+-character name, not its size)
    at_limit = client.post(f"{API}/tasks", content=_task_body(2048), headers=headers)
    problem(at_limit, 422, "name")
    fits = client.post(f"{API}/tasks", content=_task_body(200), headers=headers)
    assert fits.status_code == 201, fits.text
    assert [t["id"] for t in client.get(f"{API}/tasks", headers=user).json()["items"]] == [
        fits.json()["id"]
    ]


def test_chunked_body_over_the_limit_is_413(small_api: Any, problem: Any) -> None:
    client, user = small_api
    payload = _task_body(4000)

    def chunks() -> Any:
        for start in range(0, len(payload), 1000):
            yield payload[start : start + 1000]

    headers = {**user, "Content-Type": "application/json"}
    response = client.post(f"{API}/tasks", content=chunks(), headers=headers)
    assert "content-length" not in {k.lower() for k in response.request.headers}
    problem(response, 413)
    assert client.get(f"{API}/tasks", headers=user).json()["items"] == []


def test_malformed_requests_are_422(api: Any, problem: Any) -> None:
    before = snapshot(api)
    json_type = {"Content-Type": "application/json"}
    for raw in (b"{not json", b"[1, 2]", b'"a string"', b"", b"null", b'{"name": "t",}'):
        for url in (f"{API}/tasks", f"{API}/sequences", f"{API}/jobs", f"{API}/knowledge-bases"):
            response = api.as_user("POST", url, content=raw, headers=json_type)
            problem(response, 422)
    problem(api.as_user("GET", f"{API}/tasks/abc"), 422, "task_id")
    problem(api.as_user("GET", f"{API}/jobs/1.5"), 422, "job_id")
    problem(api.as_user("POST", f"{API}/sequences/x/cancel"), 422, "sequence_id")
    problem(
        api.as_user("GET", f"{API}/runs/1/metrics", params={"max_points": 1}), 422, "max_points"
    )
    long_key = {"Idempotency-Key": "k" * 201}
    task = {"name": "t", "env_id": "CartPole-v1"}
    problem(
        api.as_user("POST", f"{API}/tasks", json=task, headers=long_key), 422, "Idempotency-Key"
    )
    assert snapshot(api) == before


def test_json_booleans_are_not_ids_or_numbers(api: Any, ip_task: dict, problem: Any) -> None:
    # ``true`` is not task 1: a typo in a script must not silently pick a resource
    before = snapshot(api)
    cases = [
        ("/sequences", {"name": "s", "tasks": [True]}, "tasks[0]"),
        ("/jobs", {"kind": "probe", "task_id": True}, "task_id"),
        ("/tasks", {"name": "t", "env_id": "CartPole-v1", "threshold": True}, "threshold"),
    ]
    for path, body, field in cases:
        problem(api.as_user("POST", f"{API}{path}", json=body), 422, field)
    assert snapshot(api) == before


def _cursor(document: Any) -> str:
    return base64.urlsafe_b64encode(json.dumps(document).encode()).decode().rstrip("=")


def test_list_parameters_are_checked_on_every_list(api: Any, world: dict, problem: Any) -> None:
    entries = f"/knowledge-bases/{world['kb']['id']}/entries"
    bad_cursors = [
        "garbage!",
        "x",
        _cursor({"after": "1"}),
        _cursor({"after": True}),
        _cursor({"before": 1}),
        _cursor([1]),
        base64.urlsafe_b64encode(b"\xff\xfe").decode(),
        "c" * 501,
    ]
    for path in (*LIST_PATHS, entries):
        url = f"{API}{path}"
        for limit in (0, -1, 501, "ten"):
            problem(api.as_user("GET", url, params={"limit": limit}), 422, "limit")
        for cursor in bad_cursors:
            problem(api.as_user("GET", url, params={"cursor": cursor}), 422, "cursor")
        full = api.as_user("GET", url, params={"limit": 500}).json()
        assert full["next_cursor"] is None and len(full["items"]) >= 1, url
        one = api.as_user("GET", url, params={"limit": 1}).json()
        assert one["items"] == full["items"][:1], url
        assert (one["next_cursor"] is None) == (len(full["items"]) == 1), url
