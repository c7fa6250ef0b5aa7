"""PostgreSQL and Redis for the tests: real servers, skipped (or, under CI, failed) when down."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from simknot import local

POSTGRES_ADMIN_URL = os.environ.get(
    "SIMKNOT_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
REDIS_URL = os.environ.get("SIMKNOT_TEST_REDIS_URL", "redis://127.0.0.1:6379")


def unavailable(what: str, exc: Exception) -> None:
    message = f"{what} is unreachable: {exc}"
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(message)
    pytest.skip(message)


def worker_index(request: pytest.FixtureRequest) -> int:
    worker = getattr(request.config, "workerinput", {}).get("workerid", "gw0")
    return int(worker.removeprefix("gw") or 0)


def new_postgres_database(prefix: str) -> str:
    """Create an empty PostgreSQL database; its URL (skips/fails if PostgreSQL is down)."""
    try:
        return local.scratch_postgres_database(POSTGRES_ADMIN_URL, prefix)
    except Exception as exc:  # psycopg raises OperationalError subclasses
        unavailable("PostgreSQL at " + POSTGRES_ADMIN_URL, exc)
        raise


def drop_postgres_database(url: str) -> None:
    """Drop a database made by ``new_postgres_database``."""
    local.drop_postgres_database(POSTGRES_ADMIN_URL, url)


@contextlib.contextmanager
def service_stores(
    request: pytest.FixtureRequest, kind: str, prefix: str, redis_db: int
) -> Iterator[dict[str, str]]:
    """The environment of a service on ``kind``: nothing for ``sqlite`` (the embedded
    default); for ``postgresql``, a fresh database and a flushed Redis database
    ``redis_db + <xdist worker>`` as the broker, dropped on the way out."""
    if kind == "sqlite":
        yield {}
        return
    import redis

    database = new_postgres_database(prefix)
    broker = f"{REDIS_URL}/{redis_db + worker_index(request)}"  # one per xdist worker
    try:
        try:
            redis.Redis.from_url(broker, socket_connect_timeout=2).flushdb()
        except Exception as exc:  # redis.ConnectionError and friends
            unavailable("Redis at " + REDIS_URL, exc)
        yield {"SIMKNOT_DATABASE_URL": database, "SIMKNOT_BROKER_URL": broker}
    finally:
        drop_postgres_database(database)


def service_environment(data_dir: Path, extra: dict[str, str]) -> dict[str, str]:
    """This process's environment less every ``SIMKNOT_`` setting, plus the data dir and
    ``extra``: what a test's ``simknot`` processes run with."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    return {**env, "SIMKNOT_DATA_DIR": str(data_dir), **extra}
