"""HTTP edges of issue #13: 5xx and keep-alive, ``HEAD`` on health routes, odd worker input."""

from __future__ import annotations

import http.client
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
import uvicorn

WORKER_JOBS = "/api/v1/worker/jobs"


# ---- a 5xx closes the connection, and says so -----------------------------------------------


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


@pytest.fixture
def served(api: Any) -> Iterator[int]:
    """The test app behind a real uvicorn (keep-alive and all); its port."""
    port = _free_port()
    config = uvicorn.Config(api.app, port=port, lifespan="off", log_level="critical")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.started
    yield port
    server.should_exit = True
    thread.join(timeout=10)


def _crash(*_: Any, **__: Any) -> Any:
    raise RuntimeError("a bug")


def test_a_500_says_connection_close_and_the_next_request_reconnects(
    api: Any, served: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(api.app.state.stores.tasks, "page", _crash)
    connection = http.client.HTTPConnection("127.0.0.1", served, timeout=10)
    connection.request("GET", "/livez")
    first = connection.getresponse()
    first.read()
    assert first.status == 200 and not first.will_close  # keep-alive works
    connection.request("GET", "/api/v1/tasks", headers=api.user)
    crashed = connection.getresponse()
    body = crashed.read()
    assert crashed.status == 500
    assert crashed.getheader("content-type") == "application/problem+json"
    assert b"Traceback" not in body
    assert crashed.getheader("connection") == "close"
    assert crashed.will_close  # so http.client opens a new connection for the next request
    connection.request("GET", "/livez")
    after = connection.getresponse()
    assert after.status == 200, after.read()
    connection.close()


def test_every_5xx_problem_carries_connection_close(api_with: Any, problem: Any) -> None:
    offline = api_with(broker_url="redis://127.0.0.1:1/0").client
    response = offline.get("/readyz")
    problem(response, 503)
    assert response.headers["connection"] == "close"
    assert "connection" not in offline.get("/livez").headers


# ---- HEAD on the health routes --------------------------------------------------------------


@pytest.mark.parametrize("path", ["/livez", "/readyz", "/metrics"])
def test_health_routes_answer_head_like_get(api: Any, path: str) -> None:
    got = api.client.get(path)
    head = api.client.head(path)
    assert (head.status_code, got.status_code) == (200, 200), head.text
    assert head.content == b""
    assert head.headers["content-type"] == got.headers["content-type"]


def test_head_routes_stay_out_of_the_openapi_document(api: Any) -> None:
    paths = api.client.get("/openapi.json").json()["paths"]
    assert set(paths["/livez"]) == {"get"}
    assert set(paths["/readyz"]) == {"get"}


# ---- similarity row keys: ids in ASCII digits -----------------------------------------------


@pytest.mark.parametrize("key", ["²", "١", "①", "9" * 30, "2147483648", "0", "-1", " 1", ""])
def test_a_step_similarity_key_that_is_no_entry_id_is_422(
    api: Any, fake_worker: Any, sequence: dict[str, Any], problem: Any, key: str
) -> None:
    fake_worker.start(sequence["job_id"])
    problem(fake_worker.step(sequence["id"], 0, similarity={key: 0.5}), 422, f"similarity.{key}")
    matrix = api.as_user("GET", f"/api/v1/similarity-matrices/{sequence['similarity_matrix_id']}")
    assert matrix.json()["values"] == [[], []]


# ---- child jobs go only to queues workers consume -------------------------------------------


@pytest.mark.parametrize("queue", ["celery", "transfer", "Train", "train "])
def test_a_child_job_for_an_unknown_queue_is_422(
    api: Any, fake_worker: Any, sequence: dict[str, Any], problem: Any, queue: str
) -> None:
    fake_worker.start(sequence["job_id"])
    child = {"kind": "align", "parent_id": sequence["job_id"], "queue": queue}
    response = api.as_worker("POST", WORKER_JOBS, json=child, headers={"Idempotency-Key": "c"})
    body = problem(response, 422, "queue")
    assert "align" in body["detail"]  # it names the queues there are
    children = api.as_user("GET", "/api/v1/jobs", params={"parent_id": sequence["job_id"]})
    assert children.json()["items"] == []


def test_a_child_job_for_a_known_queue_is_accepted(
    api: Any, fake_worker: Any, sequence: dict[str, Any]
) -> None:
    fake_worker.start(sequence["job_id"])
    child = {"kind": "align", "parent_id": sequence["job_id"], "queue": "train"}
    response = api.as_worker("POST", WORKER_JOBS, json=child, headers={"Idempotency-Key": "c"})
    assert response.status_code == 201, response.text
    assert response.json()["queue"] == "train"
