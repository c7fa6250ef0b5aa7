"""The worker side of the job state machine, the reaper, and dispatch by Celery task name."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from fastapi.testclient import TestClient
from kombu import Connection

JOBS = "/api/v1/jobs"
WORKER_JOBS = "/api/v1/worker/jobs"


# ---- helpers --------------------------------------------------------------------------------


def _submit_train(api: Any, task_id: int) -> dict[str, Any]:
    response = api.as_user("POST", JOBS, json={"kind": "train", "task_id": task_id})
    assert response.status_code == 202, response.text
    body: dict[str, Any] = response.json()
    return body


def _job(api: Any, job_id: int) -> dict[str, Any]:
    response = api.as_user("GET", f"{JOBS}/{job_id}")
    assert response.status_code == 200, response.text
    body: dict[str, Any] = response.json()
    return body


def _sequence(api: Any, sequence_id: int) -> dict[str, Any]:
    response = api.as_user("GET", f"/api/v1/sequences/{sequence_id}")
    assert response.status_code == 200, response.text
    body: dict[str, Any] = response.json()
    return body


def _later(seconds: float) -> datetime:
    return datetime.now(UTC) + timedelta(seconds=seconds)


def _stale(api: Any) -> datetime:
    """A reaper clock at which every heartbeat sent so far is too old."""
    return _later(api.settings.heartbeat_timeout_seconds + 5)


def _drain(api: Any, queue: str) -> list[tuple[dict[str, Any], Any]]:
    """Every message waiting on ``queue`` as ``(headers, body)``, acknowledged."""
    messages = []
    with Connection(api.settings.resolved_broker_url()) as connection:
        simple = connection.SimpleQueue(queue)
        try:
            while True:
                try:
                    message = simple.get_nowait()
                except simple.Empty:
                    break
                messages.append((dict(message.headers), message.decode()))
                message.ack()
        finally:
            simple.close()
    return messages


def _first_message(api: Any, queue: str) -> tuple[dict[str, Any], Any]:
    with Connection(api.settings.resolved_broker_url()) as connection:
        simple = connection.SimpleQueue(queue)
        try:
            message = simple.get(timeout=5)
            headers, body = dict(message.headers), message.decode()
            message.ack()
        finally:
            simple.close()
    return headers, body


@pytest.fixture
def train_job(api: Any, ip_task: dict[str, Any]) -> dict[str, Any]:
    """A queued train job of the InvertedPendulum task."""
    return _submit_train(api, ip_task["id"])


@pytest.fixture
def other_worker(api: Any, fake_worker: Any) -> Any:
    """A second fake worker, with another name (the same worker token)."""
    return type(fake_worker)(api, "fake-worker-2")


@pytest.fixture
def sequence(api: Any, ip_task: dict[str, Any]) -> dict[str, Any]:
    """A queued three-step sequence of the same task."""
    response = api.as_user(
        "POST",
        "/api/v1/sequences",
        json={"name": "three", "tasks": [ip_task["id"]] * 3, "budget": "smoke"},
    )
    assert response.status_code == 202, response.text
    body: dict[str, Any] = response.json()
    return body


# ---- start ----------------------------------------------------------------------------------


def test_start_claims_a_queued_job_and_returns_its_spec(
    api: Any, fake_worker: Any, train_job: dict[str, Any], ip_task: dict[str, Any]
) -> None:
    assert train_job["status"] == "queued"
    started = fake_worker.start(train_job["id"])
    assert started["attempt"] == 1
    job = started["job"]
    assert job["status"] == "running"
    assert job["worker"] == fake_worker.name
    assert job["attempts"] == 1
    assert job["spec"]["kind"] == "train"
    assert job["spec"]["task"]["env_id"] == "InvertedPendulum-v5"
    assert job["spec"]["task"]["id"] == ip_task["id"]

    stored = _job(api, train_job["id"])
    assert stored["status"] == "running"
    assert stored["started_at"] is not None
    assert stored["heartbeat_at"] is not None
    assert stored["finished_at"] is None


def test_start_by_another_worker_while_the_holder_is_alive_conflicts(
    api: Any, fake_worker: Any, other_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    fake_worker.start(train_job["id"])
    response = api.as_worker(
        "POST", f"{WORKER_JOBS}/{train_job['id']}/start", json={"worker": other_worker.name}
    )
    problem(response, 409)
    job = _job(api, train_job["id"])
    assert job["worker"] == fake_worker.name
    assert job["attempts"] == 1


def test_start_again_by_the_same_worker_resumes_with_the_next_attempt(
    api: Any, fake_worker: Any, train_job: dict[str, Any]
) -> None:
    first = fake_worker.start(train_job["id"])
    second = fake_worker.start(train_job["id"])
    assert (first["attempt"], second["attempt"]) == (1, 2)
    job = _job(api, train_job["id"])
    assert job["status"] == "running"
    assert job["attempts"] == 2
    assert job["started_at"] == first["job"]["started_at"]


def test_start_of_an_unknown_job_is_404(api: Any, problem: Any) -> None:
    response = api.as_worker("POST", f"{WORKER_JOBS}/987654/start", json={"worker": "w"})
    problem(response, 404)


def test_start_needs_a_worker_name(api: Any, train_job: dict[str, Any], problem: Any) -> None:
    response = api.as_worker("POST", f"{WORKER_JOBS}/{train_job['id']}/start", json={})
    problem(response, 422, "worker")
    assert _job(api, train_job["id"])["status"] == "queued"


def test_user_tokens_cannot_drive_jobs(api: Any, train_job: dict[str, Any], problem: Any) -> None:
    response = api.as_user("POST", f"{WORKER_JOBS}/{train_job['id']}/start", json={"worker": "u"})
    problem(response, 403)
    assert _job(api, train_job["id"])["status"] == "queued"


# ---- heartbeat ------------------------------------------------------------------------------


def test_heartbeat_records_progress_and_phase(
    api: Any, fake_worker: Any, train_job: dict[str, Any]
) -> None:
    fake_worker.start(train_job["id"])
    response = fake_worker.heartbeat(train_job["id"], progress=0.25, phase="training")
    assert response.status_code == 200, response.text
    assert response.json() == {"status": "running", "cancel_requested": False}
    job = _job(api, train_job["id"])
    assert job["progress"] == pytest.approx(0.25)
    assert job["phase"] == "training"

    # fields a heartbeat leaves out stay as they were
    assert fake_worker.heartbeat(train_job["id"]).status_code == 200
    job = _job(api, train_job["id"])
    assert job["progress"] == pytest.approx(0.25)
    assert job["phase"] == "training"

    fake_worker.heartbeat(train_job["id"], progress=0.5, phase="evaluating")
    job = _job(api, train_job["id"])
    assert (job["progress"], job["phase"]) == (pytest.approx(0.5), "evaluating")


def test_heartbeat_from_another_worker_conflicts(
    api: Any, fake_worker: Any, other_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    fake_worker.start(train_job["id"])
    problem(other_worker.heartbeat(train_job["id"], progress=0.9, phase="stolen"), 409)
    job = _job(api, train_job["id"])
    assert job["progress"] == 0
    assert job["phase"] != "stolen"


def test_heartbeat_of_a_job_nobody_started_conflicts(
    fake_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    problem(fake_worker.heartbeat(train_job["id"], progress=0.1), 409)


def test_heartbeat_progress_outside_zero_to_one_is_rejected(
    api: Any, fake_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    fake_worker.start(train_job["id"])
    problem(fake_worker.heartbeat(train_job["id"], progress=1.5), 422, "progress")
    assert _job(api, train_job["id"])["progress"] == 0


# ---- succeed and fail -----------------------------------------------------------------------


def test_succeed_finishes_the_job(api: Any, fake_worker: Any, train_job: dict[str, Any]) -> None:
    fake_worker.start(train_job["id"])
    fake_worker.heartbeat(train_job["id"], progress=0.4)
    response = fake_worker.succeed(train_job["id"], {"final_return": 12.5})
    assert response.status_code == 200, response.text
    for job in (response.json(), _job(api, train_job["id"])):
        assert job["status"] == "succeeded"
        assert job["progress"] == 1
        assert job["finished_at"] is not None
        assert job["result"] == {"final_return": 12.5}
        assert job["error"] is None


def test_succeed_twice_with_the_same_result_is_a_no_op(
    api: Any, fake_worker: Any, train_job: dict[str, Any]
) -> None:
    fake_worker.start(train_job["id"])
    first = fake_worker.succeed(train_job["id"], {"final_return": 3.0})
    second = fake_worker.succeed(train_job["id"], {"final_return": 3.0})
    assert (first.status_code, second.status_code) == (200, 200), second.text
    assert second.json()["status"] == "succeeded"
    assert second.json()["finished_at"] == first.json()["finished_at"]


def test_succeed_again_with_another_result_conflicts(
    api: Any, fake_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    fake_worker.start(train_job["id"])
    assert fake_worker.succeed(train_job["id"], {"final_return": 3.0}).status_code == 200
    problem(fake_worker.succeed(train_job["id"], {"final_return": 4.0}), 409)
    assert _job(api, train_job["id"])["result"] == {"final_return": 3.0}


def test_succeed_of_a_job_nobody_started_conflicts(
    api: Any, fake_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    problem(fake_worker.succeed(train_job["id"], {"x": 1}), 409)
    assert _job(api, train_job["id"])["status"] == "queued"


def test_fail_records_the_message_and_the_phase(
    api: Any, fake_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    fake_worker.start(train_job["id"])
    response = fake_worker.fail(train_job["id"], "ValueError: reward diverged", phase="training")
    assert response.status_code == 200, response.text
    job = _job(api, train_job["id"])
    assert job["status"] == "failed"
    assert "reward diverged" in job["error"]
    assert "training" in job["error"]
    assert job["phase"] == "training"
    assert job["finished_at"] is not None

    # the same failure again is a no-op; success after failure is not
    assert fake_worker.fail(train_job["id"], "ValueError: reward diverged", "training").is_success
    problem(fake_worker.succeed(train_job["id"], {}), 409)
    assert _job(api, train_job["id"])["status"] == "failed"


def test_fail_without_a_message_is_rejected(
    api: Any, fake_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    fake_worker.start(train_job["id"])
    problem(fake_worker.fail(train_job["id"], ""), 422, "error")
    assert _job(api, train_job["id"])["status"] == "running"


# ---- cancel, seen from the worker -----------------------------------------------------------


def test_a_cancelled_job_tells_its_worker_to_stop(
    api: Any, fake_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    fake_worker.start(train_job["id"])
    cancel = api.as_user("POST", f"{JOBS}/{train_job['id']}/cancel")
    assert cancel.status_code == 202, cancel.text

    beat = fake_worker.heartbeat(train_job["id"], progress=0.5)
    assert beat.status_code == 200, beat.text
    assert beat.json() == {"status": "cancelled", "cancel_requested": True}
    problem(fake_worker.succeed(train_job["id"], {"final_return": 1.0}), 409)
    problem(fake_worker.fail(train_job["id"], "stopped"), 409)
    response = api.as_worker(
        "POST", f"{WORKER_JOBS}/{train_job['id']}/start", json={"worker": fake_worker.name}
    )
    problem(response, 409)
    job = _job(api, train_job["id"])
    assert job["status"] == "cancelled"
    assert job["result"] is None


def test_a_job_cancelled_while_queued_cannot_be_started(
    api: Any, fake_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    assert api.as_user("POST", f"{JOBS}/{train_job['id']}/cancel").status_code == 202
    response = api.as_worker(
        "POST", f"{WORKER_JOBS}/{train_job['id']}/start", json={"worker": fake_worker.name}
    )
    problem(response, 409)
    assert _job(api, train_job["id"])["status"] == "cancelled"


# ---- probe jobs -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("action_kind", "task_kind"), [("box", "continuous"), ("discrete", "discrete")]
)
def test_probe_result_fills_the_task_spaces(
    api: Any, fake_worker: Any, ip_task: dict[str, Any], action_kind: str, task_kind: str
) -> None:
    assert ip_task["status"] == "probing"
    response = fake_worker.probe(ip_task["probe_job_id"], action_kind)
    assert response.status_code == 200, response.text
    task = api.as_user("GET", f"/api/v1/tasks/{ip_task['id']}").json()
    assert task["status"] == "ready"
    assert task["kind"] == task_kind
    spaces = task["spaces"]
    expected = "box" if action_kind == "box" else "discrete"
    assert spaces["action_space"]["kind"] == expected
    assert spaces["observation_space"]["kind"] == expected
    assert spaces["max_episode_steps"] == 1000


def test_malformed_probe_result_is_rejected(
    api: Any, fake_worker: Any, ip_task: dict[str, Any], problem: Any
) -> None:
    job_id = ip_task["probe_job_id"]
    fake_worker.start(job_id)
    bad = {"observation_space": {"shape": [4]}, "action_space": {"kind": "box", "shape": [1]}}
    problem(fake_worker.succeed(job_id, bad), 422, "result.observation_space")
    problem(fake_worker.succeed(job_id, {"observation_space": {"kind": "box"}}), 422)
    assert _job(api, job_id)["status"] == "running"
    task = api.as_user("GET", f"/api/v1/tasks/{ip_task['id']}").json()
    assert task["status"] == "probing"
    assert task["spaces"] is None


def test_failed_probe_marks_the_task_invalid(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    job_id = ip_task["probe_job_id"]
    fake_worker.start(job_id)
    assert fake_worker.fail(job_id, "gymnasium.error.Error: no such env", "probing").is_success
    task = api.as_user("GET", f"/api/v1/tasks/{ip_task['id']}").json()
    assert task["status"] == "invalid"
    assert "no such env" in task["error"]


# ---- sequence jobs --------------------------------------------------------------------------


def test_a_sequence_job_moves_its_sequence_to_running_then_succeeded(
    api: Any, fake_worker: Any, sequence: dict[str, Any]
) -> None:
    assert _sequence(api, sequence["id"])["status"] == "queued"
    fake_worker.start(sequence["job_id"])
    body = _sequence(api, sequence["id"])
    assert body["status"] == "running"
    assert body["started_at"] is not None
    for position in range(3):
        assert fake_worker.step(sequence["id"], position, status="succeeded").is_success
    assert fake_worker.succeed(sequence["job_id"], {"steps": 3}).status_code == 200
    body = _sequence(api, sequence["id"])
    assert body["status"] == "succeeded"
    assert body["finished_at"] is not None
    assert body["error"] is None


def test_a_failed_sequence_job_fails_the_sequence_and_its_running_step(
    api: Any, fake_worker: Any, sequence: dict[str, Any]
) -> None:
    fake_worker.start(sequence["job_id"])
    assert fake_worker.step(sequence["id"], 0, status="succeeded").is_success
    assert fake_worker.step(sequence["id"], 1, status="running").is_success
    response = fake_worker.fail(sequence["job_id"], "RuntimeError: diverged", phase="transfer")
    assert response.status_code == 200, response.text
    body = _sequence(api, sequence["id"])
    assert body["status"] == "failed"
    assert "diverged" in body["error"]
    assert body["finished_at"] is not None
    assert [s["status"] for s in body["steps"]] == ["succeeded", "failed", "cancelled"]
    assert "diverged" in body["steps"][1]["error"]
    assert body["steps"][0]["error"] is None


# ---- child jobs -----------------------------------------------------------------------------


def test_a_running_job_fans_out_child_jobs_once_per_key(
    api: Any, fake_worker: Any, sequence: dict[str, Any], ip_task: dict[str, Any], problem: Any
) -> None:
    child = {
        "kind": "align",
        "parent_id": sequence["job_id"],
        "task_id": ip_task["id"],
        "spec": {"entry_id": 1},
    }
    problem(api.as_worker("POST", WORKER_JOBS, json=child), 422, "Idempotency-Key")
    # the parent is still queued
    key = {"Idempotency-Key": "align-0"}
    problem(api.as_worker("POST", WORKER_JOBS, json=child, headers=key), 409)

    fake_worker.start(sequence["job_id"])
    first = api.as_worker("POST", WORKER_JOBS, json=child, headers=key)
    assert first.status_code == 201, first.text
    body = first.json()
    assert first.headers["location"] == f"{JOBS}/{body['id']}"
    assert (body["kind"], body["status"], body["queue"]) == ("align", "queued", "align")
    assert body["parent_id"] == sequence["job_id"]
    assert body["sequence_id"] == sequence["id"]
    again = api.as_worker("POST", WORKER_JOBS, json=child, headers=key)
    assert again.json()["id"] == body["id"]
    assert again.headers.get("idempotent-replayed") == "true"
    children = api.as_user("GET", JOBS, params={"parent_id": sequence["job_id"]}).json()
    assert [j["id"] for j in children["items"]] == [body["id"]]


# ---- the reaper -----------------------------------------------------------------------------


def test_reaper_requeues_a_silent_job_and_sends_it_again(
    api: Any, fake_worker: Any, train_job: dict[str, Any]
) -> None:
    fake_worker.start(train_job["id"])
    assert len(_drain(api, "train")) == 1  # the submission's message
    outcome = api.app.state.stores.jobs.reap(now=_stale(api))
    job = _job(api, train_job["id"])
    assert job["status"] == "queued"
    assert job["worker"] is None
    assert job["attempts"] == 1
    assert job["dispatched_at"] is not None
    resent = _drain(api, "train")
    assert [(h["task"], body[1]) for h, body in resent] == [
        ("simknot.train", {"job_id": train_job["id"]})
    ]
    # it was re-queued and sent once; nothing else needed sending
    assert outcome == {"requeued": 1, "failed": 0, "resent": 0}


def test_reaper_leaves_jobs_with_recent_heartbeats_alone(
    api: Any, fake_worker: Any, ip_task: dict[str, Any], train_job: dict[str, Any]
) -> None:
    fake_worker.start(train_job["id"])
    fake_worker.heartbeat(train_job["id"], progress=0.3)
    waiting = _submit_train(api, ip_task["id"])
    almost = _later(api.settings.heartbeat_timeout_seconds - 30)
    assert api.app.state.stores.jobs.reap(now=almost) == {"requeued": 0, "failed": 0, "resent": 0}
    running = _job(api, train_job["id"])
    assert (running["status"], running["worker"]) == ("running", fake_worker.name)
    assert running["progress"] == pytest.approx(0.3)
    assert _job(api, waiting["id"])["status"] == "queued"
    assert fake_worker.heartbeat(train_job["id"]).status_code == 200


def test_reaper_fails_a_job_after_max_attempts_deliveries(
    api: Any, fake_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    max_attempts = api.settings.max_attempts
    jobs = api.app.state.stores.jobs
    for attempt in range(1, max_attempts + 1):
        worker = type(fake_worker)(api, f"worker-{attempt}")
        assert worker.start(train_job["id"])["attempt"] == attempt
        outcome = jobs.reap(now=_stale(api))
        job = _job(api, train_job["id"])
        if attempt < max_attempts:
            assert outcome["requeued"] == 1
            assert job["status"] == "queued"
    assert outcome["failed"] == 1
    assert job["status"] == "failed"
    assert "no heartbeat" in job["error"]
    assert f"worker-{max_attempts}" in job["error"]
    assert job["finished_at"] is not None
    response = api.as_worker(
        "POST", f"{WORKER_JOBS}/{train_job['id']}/start", json={"worker": "late"}
    )
    problem(response, 409)


def test_reaper_fails_the_sequence_of_a_sequence_job_it_gives_up_on(
    api: Any, fake_worker: Any, sequence: dict[str, Any]
) -> None:
    jobs = api.app.state.stores.jobs
    for _ in range(api.settings.max_attempts):
        fake_worker.start(sequence["job_id"])
        jobs.reap(now=_stale(api))
    body = _sequence(api, sequence["id"])
    assert body["status"] == "failed"
    assert "no heartbeat" in body["error"]
    assert {s["status"] for s in body["steps"]} == {"cancelled"}


def test_a_redelivered_job_belongs_to_the_new_worker(
    api: Any, fake_worker: Any, other_worker: Any, train_job: dict[str, Any], problem: Any
) -> None:
    fake_worker.start(train_job["id"])
    api.app.state.stores.jobs.reap(now=_stale(api))
    started = other_worker.start(train_job["id"])
    assert started["attempt"] == 2
    assert started["job"]["worker"] == other_worker.name
    problem(fake_worker.heartbeat(train_job["id"], progress=0.9), 409)
    response = api.as_worker(
        "POST", f"{WORKER_JOBS}/{train_job['id']}/start", json={"worker": fake_worker.name}
    )
    problem(response, 409)
    beat = other_worker.heartbeat(train_job["id"], progress=0.1)
    assert beat.status_code == 200, beat.text
    job = _job(api, train_job["id"])
    assert (job["worker"], job["progress"]) == (other_worker.name, pytest.approx(0.1))


# ---- dispatch by task name ------------------------------------------------------------------


def test_a_new_task_sends_a_probe_message_by_task_name(api: Any, ip_task: dict[str, Any]) -> None:
    job_id = ip_task["probe_job_id"]
    headers, body = _first_message(api, "probe")
    assert headers["task"] == "simknot.probe"
    assert headers["id"] == f"simknot-job-{job_id}"
    args, kwargs = body[0], body[1]
    assert args == []
    assert kwargs == {"job_id": job_id}
    job = _job(api, job_id)
    assert (job["kind"], job["queue"], job["status"]) == ("probe", "probe", "queued")
    assert job["dispatched_at"] is not None
    assert _drain(api, "probe") == []  # one message, not more


def test_a_train_job_goes_to_the_train_queue(api: Any, ip_task: dict[str, Any]) -> None:
    _drain(api, "probe")
    job = _submit_train(api, ip_task["id"])
    messages = _drain(api, "train")
    assert [(h["task"], body[1]) for h, body in messages] == [
        ("simknot.train", {"job_id": job["id"]})
    ]
    assert _drain(api, "probe") == []


@pytest.fixture
def offline_broker(api_with: Any) -> Any:
    """An app whose broker cannot be reached, and its user token's header."""
    offline = api_with(broker_url="redis://127.0.0.1:1/0")
    return offline.client, offline.user


def test_an_unreachable_broker_loses_no_job(
    offline_broker: tuple[TestClient, dict[str, str]],
) -> None:
    client, headers = offline_broker
    created = client.post(
        "/api/v1/tasks",
        json={"name": "ip", "env_id": "InvertedPendulum-v5"},
        headers=headers,
    )
    assert created.status_code == 201, created.text
    job_id = created.json()["probe_job_id"]
    job = client.get(f"{JOBS}/{job_id}", headers=headers).json()
    assert job["status"] == "queued"
    assert job["dispatched_at"] is None

    # the reaper tries again; the broker is still down, so the job still waits
    outcome = client.app.state.stores.jobs.reap(now=_later(60))
    assert outcome["resent"] == 1
    job = client.get(f"{JOBS}/{job_id}", headers=headers).json()
    assert (job["status"], job["dispatched_at"]) == ("queued", None)


def test_a_worker_that_lost_its_job_cannot_finish_it(api, fake_worker, ip_task) -> None:
    job_id = ip_task["probe_job_id"]
    fake_worker.start(job_id)
    later = datetime.now(UTC) + timedelta(seconds=api.settings.heartbeat_timeout_seconds + 5)
    api.app.state.stores.jobs.reap(now=later)
    new_worker = type(fake_worker)(api, "fake-worker-2")
    new_worker.start(job_id)
    for verb, body in (("succeed", {"result": {}}), ("fail", {"error": "x"})):
        stale = api.as_worker(
            "POST", f"/api/v1/worker/jobs/{job_id}/{verb}", json={**body, "worker": "fake-worker-1"}
        )
        assert stale.status_code == 409, stale.text
    assert api.as_user("GET", f"/api/v1/jobs/{job_id}").json()["status"] == "running"
    done = api.as_worker(
        "POST", f"/api/v1/worker/jobs/{job_id}/fail", json={"error": "x", "worker": "fake-worker-2"}
    )
    assert done.status_code == 200


def test_a_job_the_broker_lost_is_sent_again(api: Any, ip_task: dict[str, Any]) -> None:
    job_id = ip_task["probe_job_id"]
    assert len(_drain(api, "probe")) == 1  # the broker "loses" the message
    stores = api.app.state.stores
    assert stores.jobs.reap()["resent"] == 0  # recently sent: left alone
    later = datetime.now(UTC) + timedelta(seconds=api.settings.redispatch_seconds + 1)
    assert stores.jobs.reap(now=later)["resent"] == 1
    resent = _drain(api, "probe")
    assert [(h["task"], body[1]) for h, body in resent] == [("simknot.probe", {"job_id": job_id})]
    assert api.as_user("GET", f"/api/v1/jobs/{job_id}").json()["status"] == "queued"
