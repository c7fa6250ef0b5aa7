"""A real API and real Celery workers, on SQLite (embedded broker) or PostgreSQL + Redis."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from simknot.local import LocalSystem
from tests.support.databases import (
    REDIS_URL,
    drop_postgres_database,
    new_postgres_database,
    unavailable,
    worker_index,
)

FAST = {
    "SIMKNOT_HEARTBEAT_SECONDS": "1",  # workers beat every second (cancel within ~1 s)
    "SIMKNOT_HEARTBEAT_TIMEOUT_SECONDS": "8",  # the reaper takes a silent job after 8 s
    "SIMKNOT_REAPER_INTERVAL_SECONDS": "1",
}


def _environment(data_dir: Path, extra: dict[str, str]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    return {**env, "SIMKNOT_DATA_DIR": str(data_dir), **FAST, **extra}


@pytest.fixture(params=["sqlite", "postgresql"])
def system(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[LocalSystem]:
    """The API and one worker (more with ``start_worker``)."""
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    extra: dict[str, str] = {}
    database = None
    if request.param == "postgresql":
        import redis

        database = new_postgres_database("simknot_e2e")
        broker = f"{REDIS_URL}/{13 + worker_index(request)}"  # one database per xdist worker
        try:
            redis.Redis.from_url(broker, socket_connect_timeout=2).flushdb()
        except Exception as exc:  # redis.ConnectionError and friends
            unavailable("Redis at " + REDIS_URL, exc)
        extra = {"SIMKNOT_DATABASE_URL": database, "SIMKNOT_BROKER_URL": broker}
    running = LocalSystem(data_dir, _environment(data_dir, extra))
    try:
        running.start_api()
        running.start_worker()
        yield running
    finally:
        running.stop()
        if database is not None:
            drop_postgres_database(database)
