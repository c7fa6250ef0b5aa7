"""A real service app served by uvicorn in a thread, for worker-side tests over real HTTP.

The app runs on SQLite with the SQLite broker (nothing consumes it: the test drives the
worker side itself); the same endpoints run on PostgreSQL in ``tests/service``.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import uvicorn

from service.app import create_app
from service.settings import Settings

STARTUP_SECONDS = 30.0


@dataclass(frozen=True)
class LiveService:
    """A service app answering on ``url``, and its bootstrap tokens."""

    url: str
    user_token: str
    worker_token: str


def free_socket() -> socket.socket:
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    return sock


@contextlib.contextmanager
def _served(app: Any) -> Iterator[str]:
    """Serve ``app`` with uvicorn in a thread until the block ends; its base URL."""
    sock = free_socket()
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + STARTUP_SECONDS
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("the test service did not start")
        time.sleep(0.02)
    try:
        yield f"http://127.0.0.1:{sock.getsockname()[1]}"
    finally:
        server.should_exit = True
        thread.join(timeout=STARTUP_SECONDS)
        sock.close()


@pytest.fixture
def service(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[LiveService]:
    """A fresh service on SQLite files under ``tmp_path``, tokens from its data dir."""
    monkeypatch.delenv("SIMKNOT_API_TOKEN", raising=False)
    monkeypatch.delenv("SIMKNOT_WORKER_TOKEN", raising=False)
    settings = Settings(
        data_dir=tmp_path / "data",
        database_url=f"sqlite:///{tmp_path / 'simknot.sqlite'}",
        broker_url=f"sqla+sqlite:///{tmp_path / 'broker.sqlite'}",
        run_reaper=False,
    )
    with _served(create_app(settings)) as url:
        yield LiveService(
            url,
            (settings.data_dir / "api-token").read_text().strip(),
            (settings.data_dir / "worker-token").read_text().strip(),
        )
