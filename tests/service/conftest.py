"""Fixtures of the service tests: each test runs on SQLite *and* PostgreSQL, over HTTP.

SQLite: a fresh file per test, with the SQLite Celery broker next to it. PostgreSQL: one
database per test session (migrated once, truncated between tests) and Redis as the broker.
Under ``CI=true`` an unreachable PostgreSQL or Redis fails the test instead of skipping it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text

from service.app import create_app
from service.db.base import Base
from service.db.migrate import upgrade
from service.settings import Settings
from tests.support.databases import (
    REDIS_URL,
    drop_postgres_database,
    new_postgres_database,
    unavailable,
    worker_index,
)


@pytest.fixture(scope="session")
def postgres_url() -> Iterator[str]:
    """One migrated PostgreSQL database for this test process."""
    url = new_postgres_database("simknot_test")
    upgrade(url)
    yield url
    drop_postgres_database(url)


@pytest.fixture
def redis_broker_url(request: pytest.FixtureRequest) -> str:
    """A Redis database of its own per xdist worker, emptied for each test."""
    import redis

    url = f"{REDIS_URL}/{1 + worker_index(request)}"
    try:
        client = redis.Redis.from_url(url, socket_connect_timeout=2)
        client.flushdb()
        client.close()
    except Exception as exc:  # redis.ConnectionError and friends
        unavailable("Redis at " + REDIS_URL, exc)
    return url


def truncate_all(url: str) -> None:
    engine = create_engine(url)
    tables = ", ".join(f'"{t.name}"' for t in Base.metadata.sorted_tables)
    with engine.begin() as connection:
        connection.execute(text(f"TRUNCATE {tables} RESTART IDENTITY CASCADE"))
    engine.dispose()


@pytest.fixture(params=["sqlite", "postgresql"])
def backend(request: pytest.FixtureRequest, tmp_path: Path) -> dict[str, str]:
    """Database and broker URLs of one backend (the test runs once per backend)."""
    if request.param == "sqlite":
        return {
            "name": "sqlite",
            "database_url": f"sqlite:///{tmp_path / 'simknot.sqlite'}",
            "broker_url": f"sqla+sqlite:///{tmp_path / 'broker.sqlite'}",
        }
    database_url = request.getfixturevalue("postgres_url")
    truncate_all(database_url)
    return {
        "name": "postgresql",
        "database_url": database_url,
        "broker_url": request.getfixturevalue("redis_broker_url"),
    }


def make_settings(backend: dict[str, str], data_dir: Path, **overrides: Any) -> Settings:
    """Settings for a test app on ``backend`` with its data under ``data_dir``."""
    values: dict[str, Any] = {
        "data_dir": data_dir,
        "database_url": backend["database_url"],
        "broker_url": backend["broker_url"],
        "run_reaper": False,
        **overrides,
    }
    return Settings(**values)


@dataclass
class Api:
    """A running test app and clients authenticated as a user and as a worker."""

    client: TestClient
    user: dict[str, str]
    worker: dict[str, str]
    settings: Settings
    backend: str

    def as_user(self, method: str, url: str, **kwargs: Any) -> Any:
        """Request with the user token."""
        headers = {**self.user, **kwargs.pop("headers", {})}
        return self.client.request(method, url, headers=headers, **kwargs)

    def as_worker(self, method: str, url: str, **kwargs: Any) -> Any:
        """Request with the worker token."""
        headers = {**self.worker, **kwargs.pop("headers", {})}
        return self.client.request(method, url, headers=headers, **kwargs)

    @property
    def app(self) -> Any:
        """The FastAPI app."""
        return self.client.app


def _bearer(path: Path) -> dict[str, str]:
    return {"Authorization": f"Bearer {path.read_text().strip()}"}


def _start_api(
    stack: contextlib.ExitStack, backend: dict[str, str], data_dir: Path, **overrides: Any
) -> Api:
    settings = make_settings(backend, data_dir, **overrides)
    client = stack.enter_context(TestClient(create_app(settings)))
    return Api(
        client=client,
        user=_bearer(settings.data_dir / "api-token"),
        worker=_bearer(settings.data_dir / "worker-token"),
        settings=settings,
        backend=backend["name"],
    )


@pytest.fixture
def api_with(
    backend: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> Iterator[Callable[..., Api]]:
    """Build apps with other settings (``api_with(max_body_bytes=2048)``) on the backend."""
    monkeypatch.delenv("SIMKNOT_API_TOKEN", raising=False)
    monkeypatch.delenv("SIMKNOT_WORKER_TOKEN", raising=False)
    with contextlib.ExitStack() as stack:
        count = iter(range(1_000))

        def build(**overrides: Any) -> Api:
            return _start_api(stack, backend, tmp_path / f"data-{next(count)}", **overrides)

        yield build


@pytest.fixture
def api(api_with: Callable[..., Api]) -> Api:
    """The app on one backend, migrated, with its bootstrap tokens."""
    return api_with()


class FakeWorker:
    """Drives jobs through the worker endpoints the way a real worker will (no Celery)."""

    def __init__(self, api: Api, name: str = "fake-worker-1") -> None:
        self.api = api
        self.name = name

    def start(self, job_id: int) -> dict[str, Any]:
        """Claim a job; the claimed job's body."""
        response = self.api.as_worker(
            "POST", f"/api/v1/worker/jobs/{job_id}/start", json={"worker": self.name}
        )
        assert response.status_code == 200, response.text
        body: dict[str, Any] = response.json()
        return body

    def heartbeat(self, job_id: int, **fields: Any) -> Any:
        """Send a heartbeat (raw response)."""
        return self.api.as_worker(
            "POST",
            f"/api/v1/worker/jobs/{job_id}/heartbeat",
            json={"worker": self.name, **fields},
        )

    def succeed(self, job_id: int, result: dict[str, Any] | None = None) -> Any:
        """Finish a job (raw response)."""
        return self.api.as_worker(
            "POST", f"/api/v1/worker/jobs/{job_id}/succeed", json={"result": result or {}}
        )

    def fail(self, job_id: int, error: str, phase: str | None = None) -> Any:
        """Fail a job (raw response)."""
        return self.api.as_worker(
            "POST", f"/api/v1/worker/jobs/{job_id}/fail", json={"error": error, "phase": phase}
        )

    def probe(self, job_id: int, action_kind: str = "box") -> Any:
        """Answer a probe job with made-up spaces."""
        self.start(job_id)
        if action_kind == "box":
            action = {"kind": "box", "shape": [1], "low": [-3.0], "high": [3.0]}
            observation = {"kind": "box", "shape": [4], "low": [None] * 4, "high": [None] * 4}
        else:
            action = {"kind": "discrete", "shape": [], "n": 4}
            observation = {"kind": "discrete", "shape": [], "n": 16}
        return self.succeed(
            job_id,
            {"observation_space": observation, "action_space": action, "max_episode_steps": 1000},
        )

    def run(self, job_id: int, name: str = "transfer", seed: int = 0) -> int:
        """Get or create a run of a job; its id."""
        response = self.api.as_worker(
            "POST", "/api/v1/worker/runs", json={"job_id": job_id, "name": name, "seed": seed}
        )
        assert response.status_code in (200, 201), response.text
        run_id: int = response.json()["id"]
        return run_id

    def metrics(self, run_id: int, key: str, steps: list[int], values: list[float]) -> Any:
        """Post one series (raw response)."""
        return self.api.as_worker(
            "POST",
            f"/api/v1/worker/runs/{run_id}/metrics",
            json={"series": [{"key": key, "steps": steps, "values": values}]},
        )

    def entry(self, knowledge_base_id: int, task_id: int, key: str, **fields: Any) -> Any:
        """Consolidate an entry with an idempotency key (raw response)."""
        body = {"task_id": task_id, "n_transitions": 1000, "final_return": 1.0, **fields}
        return self.api.as_worker(
            "POST",
            f"/api/v1/worker/knowledge-bases/{knowledge_base_id}/entries",
            json=body,
            headers={"Idempotency-Key": key},
        )

    def step(self, sequence_id: int, position: int, **fields: Any) -> Any:
        """Update a sequence step (raw response)."""
        return self.api.as_worker(
            "PATCH", f"/api/v1/worker/sequences/{sequence_id}/steps/{position}", json=fields
        )


@pytest.fixture
def fake_worker(api: Api) -> FakeWorker:
    """A fake worker on the test app."""
    return FakeWorker(api)


def assert_problem(response: Any, status: int, field: str | None = None) -> dict[str, Any]:
    """Check a problem+json response (and, if given, that it names ``field``)."""
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body: dict[str, Any] = response.json()
    assert body["status"] == status
    assert body["title"] and body["detail"]
    assert "Traceback" not in response.text
    if field is not None:
        fields = [e["field"] for e in body.get("errors", [])]
        assert field in fields or field in body["detail"], (field, body)
    return body


@pytest.fixture
def problem() -> Any:
    """``assert_problem`` as a fixture (test modules share no imports)."""
    return assert_problem


@pytest.fixture
def ip_task(api: Api) -> dict[str, Any]:
    """A registered InvertedPendulum task (still probing)."""
    response = api.as_user(
        "POST",
        "/api/v1/tasks",
        json={"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"},
    )
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


@pytest.fixture
def kb(api: Api) -> int:
    """An empty knowledge base; its id."""
    response = api.as_user("POST", "/api/v1/knowledge-bases", json={"name": "kb"})
    assert response.status_code == 201, response.text
    kb_id: int = response.json()["id"]
    return kb_id


@pytest.fixture
def running_job(api: Api, fake_worker: FakeWorker, ip_task: dict[str, Any]) -> int:
    """A train job a fake worker has started; its id."""
    response = api.as_user("POST", "/api/v1/jobs", json={"kind": "train", "task_id": ip_task["id"]})
    assert response.status_code == 202, response.text
    job_id: int = response.json()["id"]
    fake_worker.start(job_id)
    return job_id


@pytest.fixture
def run_id(fake_worker: FakeWorker, running_job: int) -> int:
    """A run of the running job."""
    return fake_worker.run(running_job)


@pytest.fixture
def sequence(api: Api, ip_task: dict[str, Any]) -> dict[str, Any]:
    """A queued two-step sequence of the same task."""
    response = api.as_user(
        "POST", "/api/v1/sequences", json={"name": "two", "tasks": [ip_task["id"]] * 2}
    )
    assert response.status_code == 202, response.text
    body: dict[str, Any] = response.json()
    return body
