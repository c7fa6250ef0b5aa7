"""``workers/client.py`` against the real service app, served by uvicorn in a thread.

The client is used exactly as a worker uses it: a base URL and a worker token, over real HTTP
on a free local port (``ServiceClient`` builds its own ``httpx.Client`` and takes no transport,
so it cannot be pointed at a ``TestClient`` without replacing its ``http``). The app runs on
SQLite with the SQLite broker; the same endpoints run on PostgreSQL in ``tests/service``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from contract.worker import StepUpdate
from tests.workers.live_service import LiveService, free_socket
from workers import client as client_module
from workers.client import JobTakenError, ServiceClient, ServiceError

WORKER = "celery@test-1"


@pytest.fixture
def client(service: LiveService) -> Iterator[ServiceClient]:
    """The worker's client, failing at once instead of retrying."""
    worker_client = ServiceClient(service.url, service.worker_token, retries=0)
    yield worker_client
    worker_client.close()


@pytest.fixture
def sent(client: ServiceClient) -> list[str]:
    """``METHOD /path`` of every request ``client`` sends, in order (clear it to start)."""
    requests: list[str] = []

    def record(request: httpx.Request) -> None:
        requests.append(f"{request.method} {request.url.path.removeprefix('/api/v1')}")

    client.http.event_hooks = {"request": [record]}
    return requests


@pytest.fixture
def user(service: LiveService) -> Iterator[httpx.Client]:
    """Plain HTTP as the user: what submits the work a worker then does."""
    with httpx.Client(
        base_url=f"{service.url}/api/v1",
        headers={"Authorization": f"Bearer {service.user_token}"},
    ) as http:
        yield http


def _body(response: httpx.Response) -> dict[str, Any]:
    assert response.is_success, response.text
    body: dict[str, Any] = response.json()
    return body


@pytest.fixture
def task_id(user: httpx.Client) -> int:
    """A registered InvertedPendulum task (its probe job still queued)."""
    task = {"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"}
    created: int = _body(user.post("/tasks", json=task))["id"]
    return created


@pytest.fixture
def job_id(user: httpx.Client, task_id: int) -> int:
    """A queued train job."""
    created: int = _body(user.post("/jobs", json={"kind": "train", "task_id": task_id}))["id"]
    return created


@pytest.fixture
def running_job(client: ServiceClient, job_id: int) -> int:
    """The train job, claimed by ``WORKER``."""
    client.start(job_id, WORKER)
    return job_id


@pytest.fixture
def kb_id(user: httpx.Client) -> int:
    """An empty knowledge base."""
    created: int = _body(user.post("/knowledge-bases", json={"name": "kb"}))["id"]
    return created


# ---- jobs -------------------------------------------------------------------------------------


def test_a_job_is_claimed_reported_on_and_finished(client: ServiceClient, job_id: int) -> None:
    started = client.start(job_id, WORKER)
    assert (started["job"]["id"], started["job"]["status"]) == (job_id, "running")
    assert started["attempt"] == 1

    ack = client.heartbeat(job_id, WORKER, 0.25, "sampling")
    assert ack == {"status": "running", "cancel_requested": False}
    job = client.job(job_id)
    assert (job["progress"], job["phase"], job["worker"]) == (0.25, "sampling", WORKER)

    client.succeed(job_id, WORKER, {"final_return": 812.5})
    job = client.job(job_id)
    assert (job["status"], job["result"]) == ("succeeded", {"final_return": 812.5})


def test_a_failed_job_keeps_its_error_under_its_phase(
    client: ServiceClient, running_job: int
) -> None:
    client.fail(running_job, WORKER, "CUDA is not here", "training")
    job = client.job(running_job)
    assert (job["status"], job["phase"]) == ("failed", "training")
    assert job["error"] == "training: CUDA is not here"


def test_a_second_claim_is_job_taken(client: ServiceClient, running_job: int) -> None:
    with pytest.raises(JobTakenError) as taken:
        client.start(running_job, "celery@test-2")
    assert taken.value.status == 409
    assert WORKER in taken.value.detail
    with pytest.raises(JobTakenError):
        client.succeed(running_job, "celery@test-2", {})
    assert client.job(running_job)["worker"] == WORKER


def test_a_heartbeat_passes_on_a_cancel_request(
    client: ServiceClient, user: httpx.Client, running_job: int
) -> None:
    assert user.post(f"/jobs/{running_job}/cancel").status_code == 202
    assert client.heartbeat(running_job, WORKER, None, None)["cancel_requested"] is True


# ---- results ----------------------------------------------------------------------------------


def test_a_run_is_created_once_per_job_name_and_seed(
    client: ServiceClient, user: httpx.Client, running_job: int
) -> None:
    run_id = client.run(running_job, "transfer", 0, {"lr": 0.0003}, {"host": "test"})
    assert client.run(running_job, "transfer", 0, {"lr": 0.0003}, {"host": "test"}) == run_id
    assert client.run(running_job, "transfer", 1, {}, {}) != run_id
    run = _body(user.get(f"/runs/{run_id}"))
    assert (run["job_id"], run["name"], run["seed"], run["config"]) == (
        running_job,
        "transfer",
        0,
        {"lr": 0.0003},
    )


def test_metrics_are_posted_in_chunks_and_points_in_one_request(
    client: ServiceClient,
    sent: list[str],
    user: httpx.Client,
    running_job: int,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    run_id = client.run(running_job, "transfer", 0, {}, {})
    monkeypatch.setattr(client_module, "METRIC_CHUNK", 3)
    steps, values = list(range(0, 70, 10)), [float(i) - 2.5 for i in range(7)]
    sent.clear()
    client.metrics(run_id, "episode_return", steps, values)
    client.point(run_id, 70, {"episode_return": 9.5, "critic_loss": 0.125})
    assert sent == [f"POST /worker/runs/{run_id}/metrics"] * 4  # 3 + 3 + 1 points, then 1

    series = _body(user.get(f"/runs/{run_id}/metrics", params={"key": "episode_return"}))
    assert [(p["step"], p["value"]) for p in series["points"]] == [
        *zip(steps, values, strict=True),
        (70, 9.5),
    ]
    assert _body(user.get(f"/runs/{run_id}"))["metric_keys"] == ["critic_loss", "episode_return"]


def test_an_artifact_uploads_once_and_downloads_whole(
    client: ServiceClient, sent: list[str], running_job: int, tmp_path: Path
) -> None:
    source = tmp_path / "policy.pt"
    source.write_bytes(bytes(range(256)) * 1000)
    key, metadata = "job-1:policy", {"seed": 0}
    sent.clear()
    artifact_id = client.upload(source, "policy", key, running_job, metadata=metadata)
    assert client.upload(source, "policy", key, running_job, metadata=metadata) == artifact_id
    content = f"PUT /worker/artifacts/{artifact_id}/content"
    assert sent == ["POST /worker/artifacts", content, "POST /worker/artifacts"]  # bytes once

    destination = tmp_path / "downloads" / "policy.pt"
    assert client.download(artifact_id, destination) == destination
    assert destination.read_bytes() == source.read_bytes()
    assert list(destination.parent.iterdir()) == [destination]  # no .part left behind


def test_entries_are_added_once_per_key_and_listed_oldest_first(
    client: ServiceClient, kb_id: int, task_id: int, running_job: int
) -> None:
    def add(key: str, final_return: float) -> int:
        body = {"task_id": task_id, "n_transitions": 1000, "final_return": final_return}
        entry_id: int = client.add_entry(kb_id, {**body, "job_id": running_job}, key)["id"]
        return entry_id

    first, second = add("entry-1", 1.0), add("entry-2", 2.0)
    assert add("entry-1", 1.0) == first  # a redelivered job adds it once
    entries = client.entries(kb_id)
    assert [(e["id"], e["final_return"]) for e in entries] == [(first, 1.0), (second, 2.0)]


def test_a_step_update_is_what_the_sequence_then_shows(
    client: ServiceClient, user: httpx.Client, task_id: int
) -> None:
    sequence = _body(user.post("/sequences", json={"name": "two", "tasks": [task_id] * 2}))
    client.start(sequence["job_id"], WORKER)  # the sequence job drives its steps
    client.update_step(sequence["id"], 0, StepUpdate(status="running", phase="sampling"))
    steps = client.sequence(sequence["id"])["steps"]
    assert [(s["status"], s["phase"]) for s in steps] == [("running", "sampling"), ("queued", None)]


# ---- errors -----------------------------------------------------------------------------------


def _problem_detail(response: httpx.Response, status: int) -> str:
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    detail: str = response.json()["detail"]
    return detail


def test_a_4xx_problem_becomes_a_service_error_with_its_detail(
    client: ServiceClient, service: LiveService
) -> None:
    raw = httpx.Client(
        base_url=f"{service.url}/api/v1",
        headers={"Authorization": f"Bearer {service.worker_token}"},
    )
    run = {"job_id": 987654, "name": "transfer", "seed": 0, "config": {}, "info": {}}
    with raw:
        missing = _problem_detail(raw.get("/jobs/987654"), 404)
        invalid = _problem_detail(raw.post("/worker/runs", json=run), 422)

    with pytest.raises(ServiceError) as not_found:
        client.job(987654)
    assert type(not_found.value) is ServiceError
    assert (not_found.value.status, not_found.value.detail) == (404, missing)
    assert str(not_found.value) == f"HTTP 404: {missing}"

    with pytest.raises(ServiceError) as unprocessable:
        client.run(987654, "transfer", 0, {}, {})
    assert type(unprocessable.value) is ServiceError
    assert (unprocessable.value.status, unprocessable.value.detail) == (422, invalid)
    assert "job_id" in invalid


def test_a_failed_download_raises_and_writes_nothing(client: ServiceClient, tmp_path: Path) -> None:
    with pytest.raises(ServiceError) as missing:
        client.download(987654, tmp_path / "out" / "policy.pt")
    assert missing.value.status == 404 and "987654" in missing.value.detail
    assert list((tmp_path / "out").iterdir()) == []


def test_a_user_token_is_refused_on_worker_routes(service: LiveService, running_job: int) -> None:
    as_user = ServiceClient(service.url, service.user_token, retries=0)
    with pytest.raises(ServiceError) as forbidden:
        as_user.heartbeat(running_job, WORKER, None, None)
    as_user.close()
    assert forbidden.value.status == 403 and forbidden.value.detail


def test_an_unreachable_service_is_a_service_error_with_status_0() -> None:
    with free_socket() as sock:  # bound, never listening: connections are refused
        url = f"http://127.0.0.1:{sock.getsockname()[1]}"
        unreachable = ServiceClient(url, "no-token", retries=0, timeout=5.0)
        with pytest.raises(ServiceError) as error:
            unreachable.job(1)
        unreachable.close()
    assert error.value.status == 0 and "unreachable" in error.value.detail
