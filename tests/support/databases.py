"""PostgreSQL and Redis for the tests: real servers, skipped (or, under CI, failed) when down."""

from __future__ import annotations

import os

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
