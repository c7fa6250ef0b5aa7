"""A real API and real Celery workers, on SQLite (embedded broker) or PostgreSQL + Redis."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from simknot.local import LocalSystem
from tests.support.databases import service_environment, service_stores

FAST = {
    "SIMKNOT_HEARTBEAT_SECONDS": "1",  # workers beat every second (cancel within ~1 s)
    "SIMKNOT_HEARTBEAT_TIMEOUT_SECONDS": "8",  # the reaper takes a silent job after 8 s
    "SIMKNOT_REAPER_INTERVAL_SECONDS": "1",
}


@pytest.fixture(params=["sqlite", "postgresql"])
def system(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[LocalSystem]:
    """The API and one worker (more with ``start_worker``)."""
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    with service_stores(request, request.param, "simknot_e2e", 13) as extra:
        running = LocalSystem(data_dir, service_environment(data_dir, {**FAST, **extra}))
        try:
            running.start_api()
            running.start_worker()
            yield running
        finally:
            running.stop()
