"""Job state lives in the database: it survives app restarts, and the reaper loop runs."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from service.app import create_app
from tests.service.conftest import make_settings


def _auth(data_dir: Path, name: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {(data_dir / name).read_text().strip()}"}


def test_job_state_survives_a_restart_of_the_api_and_broker(
    backend: dict[str, str], tmp_path: Path
) -> None:
    data_dir = tmp_path / "data"
    settings = make_settings(backend, data_dir)
    with TestClient(create_app(settings)) as client:
        user, worker = _auth(data_dir, "api-token"), _auth(data_dir, "worker-token")
        task = client.post(
            "/api/v1/tasks", headers=user, json={"name": "cp", "env_id": "CartPole-v1"}
        ).json()
        started = client.post(
            f"/api/v1/worker/jobs/{task['probe_job_id']}/start",
            headers=worker,
            json={"worker": "w1"},
        )
        assert started.status_code == 200
        client.post(
            f"/api/v1/worker/jobs/{task['probe_job_id']}/heartbeat",
            headers=worker,
            json={"worker": "w1", "progress": 0.25, "phase": "probing"},
        )
    # A new app (new process state, new broker connection) on the same database.
    with TestClient(create_app(make_settings(backend, data_dir))) as client:
        job = client.get(f"/api/v1/jobs/{task['probe_job_id']}", headers=user).json()
        assert (job["status"], job["progress"], job["phase"], job["worker"]) == (
            "running",
            0.25,
            "probing",
            "w1",
        )
        assert (data_dir / "api-token").read_text().strip() in user["Authorization"]


def _wait_for(predicate: Any, seconds: float = 10.0) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return False


def test_the_reaper_loop_requeues_a_silent_job(backend: dict[str, str], tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    settings = make_settings(
        backend,
        data_dir,
        run_reaper=True,
        reaper_interval_seconds=0.2,
        heartbeat_timeout_seconds=0.5,
        max_attempts=2,
    )
    with TestClient(create_app(settings)) as client:
        user, worker = _auth(data_dir, "api-token"), _auth(data_dir, "worker-token")
        task = client.post(
            "/api/v1/tasks", headers=user, json={"name": "cp", "env_id": "CartPole-v1"}
        ).json()
        job_url = f"/api/v1/jobs/{task['probe_job_id']}"
        start = f"/api/v1/worker/jobs/{task['probe_job_id']}/start"
        assert client.post(start, headers=worker, json={"worker": "w1"}).status_code == 200

        def status() -> str:
            return str(client.get(job_url, headers=user).json()["status"])

        assert _wait_for(lambda: status() == "queued"), "the reaper did not re-queue the job"
        assert client.get(job_url, headers=user).json()["worker"] is None
        assert client.post(start, headers=worker, json={"worker": "w2"}).status_code == 200
        assert _wait_for(lambda: status() == "failed"), "the reaper did not fail the job"
        job = client.get(job_url, headers=user).json()
        assert "no heartbeat" in job["error"] and job["attempts"] == 2


def test_a_lost_database_connection_is_a_503_then_recovers(
    postgres_url: str, redis_broker_url: str, tmp_path: Path
) -> None:
    """What a PostgreSQL restart does to the pool (SQLite has no connections to lose)."""
    from sqlalchemy import create_engine, text

    from tests.service.conftest import truncate_all

    truncate_all(postgres_url)
    backend = {"name": "postgresql", "database_url": postgres_url, "broker_url": redis_broker_url}
    data_dir = tmp_path / "data"
    with TestClient(create_app(make_settings(backend, data_dir))) as client:
        user = _auth(data_dir, "api-token")
        task = client.post(
            "/api/v1/tasks", headers=user, json={"name": "cp", "env_id": "CartPole-v1"}
        ).json()
        url = f"/api/v1/jobs/{task['probe_job_id']}"
        assert client.get(url, headers=user).status_code == 200
        database = backend["database_url"].rsplit("/", 1)[1]
        admin = create_engine(backend["database_url"].rsplit("/", 1)[0] + "/test")
        with admin.begin() as connection:  # what a database restart does to the pool
            connection.execute(
                text(
                    "SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
                    "WHERE datname = :name AND pid <> pg_backend_pid()"
                ),
                {"name": database},
            )
        admin.dispose()
        statuses = [client.get(url, headers=user).status_code for _ in range(12)]
        assert 503 in statuses, statuses
        assert set(statuses) <= {200, 503}
        assert statuses[-1] == 200
        assert client.get(url, headers=user).json()["id"] == task["probe_job_id"]
