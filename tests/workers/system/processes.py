"""Real processes for the end-to-end tests: ``simknot api`` and ``simknot worker``."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[3]
SIMKNOT = [sys.executable, "-m", "workers.cli.main"]


def free_port() -> int:
    """A port nothing listens on."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


@dataclass
class System:
    """An API and its workers, on one data dir and one database and broker."""

    data_dir: Path
    env: dict[str, str]
    port: int = field(default_factory=free_port)
    api: subprocess.Popen[bytes] | None = None
    workers: list[subprocess.Popen[bytes]] = field(default_factory=list)

    @property
    def url(self) -> str:
        """The API's base URL."""
        return f"http://127.0.0.1:{self.port}"

    def start_api(self) -> None:
        """Start ``simknot api`` and wait until it is ready."""
        log = (self.data_dir / "api.log").open("ab")
        self.api = subprocess.Popen(
            [
                *SIMKNOT,
                "api",
                "--data-dir",
                str(self.data_dir),
                "--port",
                str(self.port),
                "--log-level",
                "warning",
            ],
            cwd=ROOT,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            assert self.api.poll() is None, (self.data_dir / "api.log").read_text()
            try:
                if httpx.get(f"{self.url}/readyz", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise AssertionError("the API was not ready in 60 s")

    def start_worker(self) -> subprocess.Popen[bytes]:
        """Start a ``simknot worker`` (its own process group, so SIGKILL takes its children)."""
        log = (self.data_dir / f"worker-{len(self.workers)}.log").open("ab")
        worker = subprocess.Popen(
            [
                *SIMKNOT,
                "worker",
                "--data-dir",
                str(self.data_dir),
                "--api-url",
                self.url,
                "--log-level",
                "info",
            ],
            cwd=ROOT,
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.workers.append(worker)
        return worker

    def wait_until_consuming(self, worker: subprocess.Popen[bytes], seconds: float = 120) -> None:
        """Wait until ``worker`` consumes its queues (Celery logs ``<hostname> ready.``)."""
        log = self.data_dir / f"worker-{self.workers.index(worker)}.log"
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            assert worker.poll() is None, self.logs()
            if " ready." in log.read_text(errors="replace"):
                return
            time.sleep(0.2)
        raise AssertionError(f"worker {worker.pid} not ready in {seconds:.0f} s\n{self.logs()}")

    def kill(self, worker: subprocess.Popen[bytes]) -> None:
        """SIGKILL a worker and its pool processes, as a crash would."""
        os.killpg(worker.pid, signal.SIGKILL)
        worker.wait(timeout=30)

    def stop(self) -> None:
        """Stop everything that still runs."""
        for worker in self.workers:
            if worker.poll() is None:
                os.killpg(worker.pid, signal.SIGTERM)
        for worker in self.workers:
            try:
                worker.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(worker.pid, signal.SIGKILL)
        if self.api is not None and self.api.poll() is None:
            self.api.terminate()
            self.api.wait(timeout=20)

    def client(self) -> httpx.Client:
        """An HTTP client with the user token."""
        token = (self.data_dir / "api-token").read_text().strip()
        return httpx.Client(
            base_url=f"{self.url}/api/v1",
            headers={"Authorization": f"Bearer {token}"},
            timeout=30,
        )

    def logs(self) -> str:
        """Every log, for assertion messages."""
        return "\n".join(
            f"--- {p.name}\n{p.read_text()[-4000:]}" for p in sorted(self.data_dir.glob("*.log"))
        )


def wait_for(check: Any, seconds: float, every: float = 0.25) -> Any:
    """Poll ``check()`` until it returns something truthy; that value (or ``None``)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(every)
    return None


def ready_task(client: Any, body: dict[str, Any]) -> int:
    """Register a task and wait for its probe; its id (the task must come out ``ready``)."""
    response = client.post("/tasks", json=body)
    assert response.status_code == 201, response.text
    task_id: int = response.json()["id"]
    task = wait_for(
        lambda: (t := client.get(f"/tasks/{task_id}").json())["status"] != "probing" and t,
        120,
        every=0.5,
    )
    assert task and task["status"] == "ready", task
    return task_id
