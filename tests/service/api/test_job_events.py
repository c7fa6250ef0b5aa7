"""A job's history (``GET /jobs/{id}/events``), its heartbeat age and stale flag, and the
``?kind=`` and ``?worker=`` filters, over HTTP on both backends."""

from __future__ import annotations

import re
from datetime import UTC, datetime, timedelta
from typing import Any

import pytest
from sqlalchemy import func, select, update

from service.db.models import Job, JobEvent
from tests.service.lists import walk

API = "/api/v1"
JOBS = f"{API}/jobs"
WORKER_JOBS = f"{API}/worker/jobs"
NO_HEARTBEAT = re.compile(r"^no heartbeat for \d+ s$")


# ---- helpers --------------------------------------------------------------------------------


def submit(api: Any, **body: Any) -> dict[str, Any]:
    response = api.as_user("POST", JOBS, json=body)
    assert response.status_code == 202, response.text
    job: dict[str, Any] = response.json()
    return job


def get_job(api: Any, job_id: int) -> dict[str, Any]:
    response = api.as_user("GET", f"{JOBS}/{job_id}")
    assert response.status_code == 200, response.text
    job: dict[str, Any] = response.json()
    return job


def events(api: Any, job_id: int) -> list[dict[str, Any]]:
    """Every event of a job (one page of 500 is plenty)."""
    response = api.as_user("GET", f"{JOBS}/{job_id}/events", params={"limit": 500})
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["next_cursor"] is None
    items: list[dict[str, Any]] = body["items"]
    assert all(e["job_id"] == job_id for e in items)
    assert [e["id"] for e in items] == sorted(e["id"] for e in items)
    return items


def names(api: Any, job_id: int) -> list[str]:
    return [e["event"] for e in events(api, job_id)]


def detail(api: Any, job_id: int, event: str) -> dict[str, Any]:
    """The detail of the job's only ``event``."""
    found = [e["detail"] for e in events(api, job_id) if e["event"] == event]
    assert len(found) == 1, found
    return found[0]


def train(api: Any, task_id: int) -> dict[str, Any]:
    return submit(api, kind="train", task_id=task_id)


def stale_clock(api: Any) -> datetime:
    """A reaper clock at which every heartbeat sent so far is too old."""
    return datetime.now(UTC) + timedelta(seconds=api.settings.heartbeat_timeout_seconds + 5)


def set_times(api: Any, job_id: int, **times: datetime | None) -> None:
    """Move a job's timestamps in the database (a worker that went silent long ago)."""
    with api.app.state.stores.jobs.ctx.writing() as session:
        session.execute(update(Job).where(Job.id == job_id).values(**times))


def event_rows(api: Any) -> int:
    with api.app.state.stores.jobs.ctx.reading() as session:
        count: int = session.scalar(select(func.count()).select_from(JobEvent))
        return count


@pytest.fixture
def other_worker(api: Any, fake_worker: Any) -> Any:
    return type(fake_worker)(api, "fake-worker-2")


# ---- the history of one job -----------------------------------------------------------------


def test_submit_start_phase_change_succeed(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    job_id = train(api, ip_task["id"])["id"]
    assert names(api, job_id) == ["queued", "dispatched"]

    fake_worker.start(job_id)
    for beat in (
        {"progress": 0.1, "phase": "training"},  # a new phase: one event
        {"progress": 0.2, "phase": "training"},  # the same phase: none
        {"progress": 0.3},  # no phase: none
        {},
    ):
        assert fake_worker.heartbeat(job_id, **beat).status_code == 200
    assert fake_worker.succeed(job_id, {"final_return": 1.0}).status_code == 200

    history = events(api, job_id)
    assert [e["event"] for e in history] == [
        "queued",
        "dispatched",
        "started",
        "phase",
        "succeeded",
    ]
    queued, dispatched, started, phase, succeeded = (e["detail"] for e in history)
    assert queued == {"kind": "train", "queue": "train", "parent_id": None}
    assert dispatched == {}
    assert started == {"worker": fake_worker.name, "attempt": 1}
    assert phase == {"phase": "training", "progress": pytest.approx(0.1)}
    assert succeeded == {"worker": fake_worker.name}
    times = [datetime.fromisoformat(e["at"]) for e in history]
    assert times == sorted(times)
    assert all(t.utcoffset() == timedelta(0) for t in times)
    job = get_job(api, job_id)
    assert times[0] == datetime.fromisoformat(job["created_at"])
    assert times[-1] == datetime.fromisoformat(job["finished_at"])

    # a repeated succeed is a no-op and records nothing
    assert fake_worker.succeed(job_id, {"final_return": 1.0}).status_code == 200
    assert len(events(api, job_id)) == 5


def test_every_phase_change_is_one_event(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    job_id = train(api, ip_task["id"])["id"]
    fake_worker.start(job_id)
    for phase in ("training", "training", "evaluating", "evaluating", "training"):
        fake_worker.heartbeat(job_id, progress=0.5, phase=phase)
    phases = [e["detail"]["phase"] for e in events(api, job_id) if e["event"] == "phase"]
    assert phases == ["training", "evaluating", "training"]


def test_probe_and_sequence_jobs_are_queued_and_dispatched(
    api: Any, ip_task: dict[str, Any], sequence: dict[str, Any]
) -> None:
    probe_id = ip_task["probe_job_id"]
    assert names(api, probe_id) == ["queued", "dispatched"]
    assert detail(api, probe_id, "queued") == {"kind": "probe", "queue": "probe", "parent_id": None}
    assert names(api, sequence["job_id"]) == ["queued", "dispatched"]
    assert detail(api, sequence["job_id"], "queued") == {
        "kind": "sequence",
        "queue": "sequence",
        "parent_id": None,
    }


def test_fail_records_the_error_truncated(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    job_id = train(api, ip_task["id"])["id"]
    fake_worker.start(job_id)
    message = "CUDA out of memory " + "x" * 5000
    assert fake_worker.fail(job_id, message, phase="training").status_code == 200
    assert names(api, job_id) == ["queued", "dispatched", "started", "failed"]
    failed = detail(api, job_id, "failed")
    assert failed["phase"] == "training" and failed["worker"] == fake_worker.name
    assert failed["error"].startswith("training: CUDA out of memory xxx")
    assert len(failed["error"]) == 1000
    assert get_job(api, job_id)["error"] == f"training: {message}"  # the job keeps it all

    assert fake_worker.fail(job_id, message, phase="training").status_code == 200  # a repeat
    assert len(events(api, job_id)) == 4


# ---- cancel ---------------------------------------------------------------------------------


def test_cancel_of_a_queued_job(api: Any, fake_worker: Any, ip_task: dict[str, Any]) -> None:
    job_id = train(api, ip_task["id"])["id"]
    assert api.as_user("POST", f"{JOBS}/{job_id}/cancel").status_code == 202
    assert names(api, job_id) == ["queued", "dispatched", "cancel_requested", "cancelled"]
    assert detail(api, job_id, "cancel_requested") == {"status": "queued"}
    assert detail(api, job_id, "cancelled") == {"from_status": "queued", "with_job": job_id}

    # cancelling again changes nothing and records nothing
    assert api.as_user("POST", f"{JOBS}/{job_id}/cancel").status_code == 202
    assert len(events(api, job_id)) == 4


def test_cancel_of_a_running_job_and_its_child(
    api: Any, fake_worker: Any, sequence: dict[str, Any], ip_task: dict[str, Any]
) -> None:
    parent = sequence["job_id"]
    fake_worker.start(parent)
    child = api.as_worker(
        "POST",
        WORKER_JOBS,
        json={
            "kind": "align",
            "parent_id": parent,
            "task_id": ip_task["id"],
            "spec": {"entry_id": 1},
        },
        headers={"Idempotency-Key": "align-0"},
    )
    assert child.status_code == 201, child.text
    child_id = child.json()["id"]
    assert detail(api, child_id, "queued") == {
        "kind": "align",
        "queue": "align",
        "parent_id": parent,
    }

    cancelled = api.as_user("POST", f"{API}/sequences/{sequence['id']}/cancel")
    assert cancelled.status_code == 202, cancelled.text
    assert names(api, parent) == [
        "queued",
        "dispatched",
        "started",
        "cancel_requested",
        "cancelled",
    ]
    assert detail(api, parent, "cancel_requested") == {"status": "running"}
    assert detail(api, parent, "cancelled") == {"from_status": "running", "with_job": parent}
    assert names(api, child_id) == ["queued", "dispatched", "cancelled"]
    assert detail(api, child_id, "cancelled") == {"from_status": "queued", "with_job": parent}

    # the worker's next heartbeat learns of it, and records nothing
    beat = fake_worker.heartbeat(parent, progress=0.5, phase="training")
    assert beat.json()["cancel_requested"] is True
    assert len(events(api, parent)) == 5


def test_deleting_a_sequence_deletes_its_jobs_history(
    api: Any, sequence: dict[str, Any], problem: Any
) -> None:
    job_id = sequence["job_id"]
    before = event_rows(api)
    api.as_user("POST", f"{API}/sequences/{sequence['id']}/cancel")
    assert api.as_user("DELETE", f"{API}/sequences/{sequence['id']}").status_code == 204
    problem(api.as_user("GET", f"{JOBS}/{job_id}/events"), 404)
    assert event_rows(api) == before - 2  # its queued and dispatched went with it


# ---- the reaper -----------------------------------------------------------------------------


def test_reaper_requeue_then_failure(api: Any, ip_task: dict[str, Any], fake_worker: Any) -> None:
    job_id = train(api, ip_task["id"])["id"]
    jobs = api.app.state.stores.jobs
    max_attempts = api.settings.max_attempts
    for attempt in range(1, max_attempts + 1):
        type(fake_worker)(api, f"worker-{attempt}").start(job_id)
        jobs.reap(now=stale_clock(api))

    history = events(api, job_id)
    expected = ["queued", "dispatched"]
    expected += ["started", "requeued", "dispatched"] * (max_attempts - 1)
    expected += ["started", "failed"]
    assert [e["event"] for e in history] == expected

    requeued = [e["detail"] for e in history if e["event"] == "requeued"]
    for attempt, one in enumerate(requeued, start=1):
        assert one["attempt"] == attempt and one["worker"] == f"worker-{attempt}"
        assert NO_HEARTBEAT.match(one["reason"]), one
    resent = [e["detail"] for e in history if e["event"] == "dispatched"]
    assert resent == [{}] + [{"resend": True}] * (max_attempts - 1)
    starts = [e["detail"]["attempt"] for e in history if e["event"] == "started"]
    assert starts == list(range(1, max_attempts + 1))
    failed = history[-1]["detail"]
    assert failed["attempt"] == max_attempts and failed["worker"] == f"worker-{max_attempts}"
    assert NO_HEARTBEAT.match(failed["reason"]), failed
    assert failed["error"] == get_job(api, job_id)["error"]
    assert "worker lost" in failed["error"]


def test_a_job_the_broker_never_took_has_no_dispatched_event(api_with: Any) -> None:
    offline = api_with(broker_url="redis://127.0.0.1:1/0")
    created = offline.as_user(
        "POST", f"{API}/tasks", json={"name": "ip", "env_id": "InvertedPendulum-v5"}
    )
    assert created.status_code == 201, created.text
    job_id = created.json()["probe_job_id"]
    offline.app.state.stores.jobs.reap(now=datetime.now(UTC) + timedelta(seconds=60))
    history = offline.as_user("GET", f"{JOBS}/{job_id}/events").json()["items"]
    assert [e["event"] for e in history] == ["queued"]


# ---- reading events -------------------------------------------------------------------------


def test_events_are_paged(api: Any, fake_worker: Any, ip_task: dict[str, Any]) -> None:
    job_id = train(api, ip_task["id"])["id"]
    fake_worker.start(job_id)
    for i in range(7):
        fake_worker.heartbeat(job_id, progress=i / 10, phase=f"phase-{i}")
    fake_worker.succeed(job_id)
    every = [e["id"] for e in events(api, job_id)]
    assert len(every) == 3 + 7 + 1
    for limit, pages in ((1, 11), (3, 4), (11, 1), (500, 1)):
        assert walk(api, f"/jobs/{job_id}/events", limit) == (every, pages)


def test_events_of_an_unknown_job_are_404(api: Any, problem: Any) -> None:
    body = problem(api.as_user("GET", f"{JOBS}/987654/events"), 404)
    assert "987654" in body["detail"]
    problem(api.as_user("GET", f"{JOBS}/0/events"), 422)


def test_a_bad_cursor_is_422(api: Any, ip_task: dict[str, Any], problem: Any) -> None:
    response = api.as_user(
        "GET", f"{JOBS}/{ip_task['probe_job_id']}/events", params={"cursor": "nonsense"}
    )
    problem(response, 422, "cursor")


def test_any_token_reads_events_and_none_is_401(
    api: Any, ip_task: dict[str, Any], problem: Any
) -> None:
    url = f"{JOBS}/{ip_task['probe_job_id']}/events"
    assert api.as_worker("GET", url).status_code == 200
    problem(api.client.get(url), 401)


# ---- heartbeat age and stale ----------------------------------------------------------------


def test_a_fresh_running_job_has_an_age_and_is_not_stale(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    job = train(api, ip_task["id"])
    assert (job["heartbeat_age_seconds"], job["stale"]) == (None, False)  # queued
    started = fake_worker.start(job["id"])["job"]
    assert 0 <= started["heartbeat_age_seconds"] < 5 and started["stale"] is False
    read = get_job(api, job["id"])
    assert 0 <= read["heartbeat_age_seconds"] < 5 and read["stale"] is False

    fake_worker.succeed(job["id"])
    done = get_job(api, job["id"])
    assert (done["heartbeat_age_seconds"], done["stale"]) == (None, False)


def test_a_silent_running_job_is_stale_until_the_reaper_takes_it(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    timeout = api.settings.heartbeat_timeout_seconds
    silent, alive = train(api, ip_task["id"])["id"], train(api, ip_task["id"])["id"]
    fake_worker.start(silent)
    fake_worker.start(alive)
    set_times(api, silent, heartbeat_at=datetime.now(UTC) - timedelta(seconds=timeout + 10))

    job = get_job(api, silent)
    assert job["status"] == "running" and job["stale"] is True
    assert timeout + 10 <= job["heartbeat_age_seconds"] < timeout + 20
    listed = {j["id"]: j for j in api.as_user("GET", JOBS, params={"limit": 500}).json()["items"]}
    assert listed[silent]["stale"] is True and listed[alive]["stale"] is False
    assert listed[alive]["heartbeat_age_seconds"] < 5

    # the reaper agrees: it takes exactly the stale job
    assert api.app.state.stores.jobs.reap()["requeued"] == 1
    job = get_job(api, silent)
    assert (job["status"], job["heartbeat_age_seconds"], job["stale"]) == ("queued", None, False)
    assert get_job(api, alive)["status"] == "running"


def test_age_counts_from_the_start_before_the_first_heartbeat(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    timeout = api.settings.heartbeat_timeout_seconds
    job_id = train(api, ip_task["id"])["id"]
    fake_worker.start(job_id)
    set_times(api, job_id, heartbeat_at=None, started_at=datetime.now(UTC) - timedelta(seconds=30))
    job = get_job(api, job_id)
    assert 30 <= job["heartbeat_age_seconds"] < 40 and job["stale"] is False
    set_times(api, job_id, started_at=datetime.now(UTC) - timedelta(seconds=timeout + 1))
    assert get_job(api, job_id)["stale"] is True


# ---- filters --------------------------------------------------------------------------------


def test_kind_filter_knows_transfer_matrix(
    api: Any, ip_task: dict[str, Any], kb: int, problem: Any
) -> None:
    train(api, ip_task["id"])
    matrix = submit(api, kind="transfer-matrix", task_ids=[ip_task["id"]], knowledge_base_id=kb)
    listed = api.as_user("GET", JOBS, params={"kind": "transfer-matrix"})
    assert listed.status_code == 200, listed.text
    assert [j["id"] for j in listed.json()["items"]] == [matrix["id"]]
    trains = api.as_user("GET", JOBS, params={"kind": "train"}).json()["items"]
    assert [j["kind"] for j in trains] == ["train"]
    problem(api.as_user("GET", JOBS, params={"kind": "bogus"}), 422, "kind")


def test_worker_filter_is_an_exact_match(
    api: Any, fake_worker: Any, other_worker: Any, ip_task: dict[str, Any], problem: Any
) -> None:
    first, second, waiting = (train(api, ip_task["id"])["id"] for _ in range(3))
    fake_worker.start(first)
    other_worker.start(second)

    def held_by(name: str, **params: Any) -> list[int]:
        response = api.as_user("GET", JOBS, params={"worker": name, **params})
        assert response.status_code == 200, response.text
        return [j["id"] for j in response.json()["items"]]

    assert held_by(fake_worker.name) == [first]
    assert held_by(other_worker.name) == [second]
    assert held_by("fake-worker") == []  # a prefix is not a match
    assert held_by(fake_worker.name.upper()) == []
    assert held_by(fake_worker.name, status="queued") == []
    assert held_by(fake_worker.name, kind="train", status="running") == [first]
    assert waiting not in held_by(fake_worker.name) + held_by(other_worker.name)
    problem(api.as_user("GET", JOBS, params={"worker": ""}), 422, "worker")
    problem(api.as_user("GET", JOBS, params={"worker": "w" * 201}), 422, "worker")
