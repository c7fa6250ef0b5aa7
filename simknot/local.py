"""SimKnoT's processes on this machine: started on free ports, waited for, stopped.

One harness for everything that runs the real processes: the system and browser tests, the
benchmarks, ``make demo``, and a notebook that wants a server of its own::

    from simknot.local import LocalSystem

    with LocalSystem(Path("data")) as system:  # the embedded default: SQLite, local broker
        system.start_serve()  # `simknot serve`: the API and one worker
        print(system.url, system.token)

or ``start_api()`` and any number of ``start_worker()`` on one data dir, database and broker (a
PostgreSQL URL and a Redis broker in ``env``: :func:`scratch_postgres_database` makes a
throwaway database). Nothing here imports the service or the workers: they run as processes.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any, TypeVar

import httpx

SIMKNOT = [sys.executable, "-m", "workers.cli.main"]
"""The ``simknot`` command, run by this interpreter (so a virtual environment's is used)."""

T = TypeVar("T")


class ProcessError(RuntimeError):
    """A process exited or never became ready; the message ends with its logs."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def wait_ready(url: str, process: subprocess.Popen[bytes], seconds: float = 120) -> None:
    """Poll ``{url}/readyz`` until it answers 200.

    Raises:
        ProcessError: ``process`` exited first, or ``seconds`` passed.
    """
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise ProcessError(f"{url}: the server exited with status {process.returncode}")
        try:
            with urllib.request.urlopen(f"{url}/readyz", timeout=2) as response:
                if response.status == 200:
                    return
        except (OSError, urllib.error.URLError):
            pass
        time.sleep(0.2)
    raise ProcessError(f"{url}: GET /readyz did not answer 200 within {seconds:.0f} s")


def stop(process: subprocess.Popen[bytes], seconds: float = 20) -> None:
    """SIGTERM ``process`` (its whole group if it leads one), SIGKILL after ``seconds``."""
    if process.poll() is not None:
        return
    try:
        leads_group = os.getpgid(process.pid) == process.pid
    except ProcessLookupError:  # it exited just now
        process.wait()
        return
    send: Callable[[int], None] = (
        (lambda sig: os.killpg(process.pid, sig)) if leads_group else process.send_signal
    )
    send(signal.SIGTERM)
    try:
        process.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        send(signal.SIGKILL)
        process.wait(timeout=30)


def wait_for(check: Callable[[], T], seconds: float, every: float = 0.25) -> T | None:
    """Poll ``check()`` until it returns something truthy; that value, or ``None``."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(every)
    return None


@dataclass
class LocalSystem:
    """SimKnoT's processes on one data dir (and one database and broker, from ``env``).

    Attributes:
        data_dir: The service's data dir (``SIMKNOT_DATA_DIR``); logs are written into it.
        env: The processes' environment (``None``: this process's, ``SIMKNOT_DATA_DIR`` set).
        port: The API's port (a free one by default).
    """

    data_dir: Path
    env: dict[str, str] | None = None
    port: int = field(default_factory=free_port)
    api: subprocess.Popen[bytes] | None = None
    workers: list[subprocess.Popen[bytes]] = field(default_factory=list)
    _logs: list[IO[bytes]] = field(default_factory=list, repr=False)

    @property
    def url(self) -> str:
        """The API's base URL."""
        return f"http://127.0.0.1:{self.port}"

    @property
    def token(self) -> str:
        """The user token the API wrote on its first start."""
        return (self.data_dir / "api-token").read_text().strip()

    def _start(self, args: list[str], log_name: str, own_group: bool) -> subprocess.Popen[bytes]:
        log = (self.data_dir / log_name).open("ab")
        self._logs.append(log)
        env = self.env if self.env is not None else dict(os.environ)
        return subprocess.Popen(
            [*SIMKNOT, *args],
            env={**env, "SIMKNOT_DATA_DIR": str(self.data_dir)},
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=own_group,
        )

    def _serve(self, command: str, log_name: str, seconds: float) -> subprocess.Popen[bytes]:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        args = [command, "--data-dir", str(self.data_dir), "--port", str(self.port)]
        self.api = self._start([*args, "--log-level", "warning"], log_name, own_group=False)
        try:
            wait_ready(self.url, self.api, seconds)
        except ProcessError as error:
            raise ProcessError(f"{error}\n{self.logs()}") from None
        return self.api

    def start_serve(self, seconds: float = 120) -> subprocess.Popen[bytes]:
        """Start ``simknot serve`` (the API and one worker) and wait until it is ready."""
        return self._serve("serve", "serve.log", seconds)

    def start_api(self, seconds: float = 60) -> subprocess.Popen[bytes]:
        """Start ``simknot api`` and wait until it is ready."""
        return self._serve("api", "api.log", seconds)

    def start_worker(self) -> subprocess.Popen[bytes]:
        """Start a ``simknot worker`` in its own process group (a SIGKILL takes its pool too)."""
        args = ["worker", "--data-dir", str(self.data_dir), "--api-url", self.url]
        worker = self._start(
            [*args, "--log-level", "info"], f"worker-{len(self.workers)}.log", own_group=True
        )
        self.workers.append(worker)
        return worker

    def wait_until_consuming(self, worker: subprocess.Popen[bytes], seconds: float = 120) -> None:
        """Wait until ``worker`` consumes its queues (Celery logs ``<hostname> ready.``).

        Raises:
            ProcessError: the worker exited first, or ``seconds`` passed.
        """
        log = self.data_dir / f"worker-{self.workers.index(worker)}.log"
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            if worker.poll() is not None:
                raise ProcessError(f"worker {worker.pid} exited\n{self.logs()}")
            if " ready." in log.read_text(errors="replace"):
                return
            time.sleep(0.2)
        raise ProcessError(f"worker {worker.pid} not ready in {seconds:.0f} s\n{self.logs()}")

    def kill(self, worker: subprocess.Popen[bytes]) -> None:
        """SIGKILL a worker and its pool processes, as a crash would."""
        os.killpg(worker.pid, signal.SIGKILL)
        worker.wait(timeout=30)

    def stop(self) -> None:
        """Stop the workers, then the API (SIGTERM, SIGKILL after 20 s), and close the logs."""
        for worker in self.workers:
            stop(worker)
        if self.api is not None:
            stop(self.api, seconds=90)
        for log in self._logs:
            log.close()
        self._logs.clear()

    def client(self, timeout: float = 30) -> httpx.Client:
        """An HTTP client of ``/api/v1`` with the user token."""
        return httpx.Client(
            base_url=f"{self.url}/api/v1",
            headers={"Authorization": f"Bearer {self.token}"},
            timeout=timeout,
        )

    def logs(self, tail: int = 4000) -> str:
        """The last ``tail`` characters of every log, for error messages."""
        return "\n".join(
            f"--- {p.name}\n{p.read_text(errors='replace')[-tail:]}"
            for p in sorted(self.data_dir.glob("*.log"))
        )

    def __enter__(self) -> LocalSystem:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()


def ready_task(client: httpx.Client, body: dict[str, Any], seconds: float = 120) -> int:
    """Register a task and wait for its probe; its id.

    Raises:
        ProcessError: the task was refused, or did not come out ``ready`` in ``seconds``.
    """
    response = client.post("/tasks", json=body)
    if response.status_code != 201:
        raise ProcessError(f"POST /tasks: {response.status_code} {response.text}")
    task_id: int = response.json()["id"]
    task = wait_for(
        lambda: (t := client.get(f"/tasks/{task_id}").json())["status"] != "probing" and t,
        seconds,
        every=0.5,
    )
    if not task or task["status"] != "ready":
        raise ProcessError(f"task {task_id} is not ready: {task}")
    return task_id


def scratch_postgres_database(admin_url: str, prefix: str = "simknot") -> str:
    """Create an empty PostgreSQL database through ``admin_url``; its URL."""
    from sqlalchemy import create_engine, text

    name = f"{prefix}_{uuid.uuid4().hex[:10]}"
    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    try:
        with admin.connect() as connection:
            connection.execute(text(f'CREATE DATABASE "{name}"'))
    finally:
        admin.dispose()
    return admin_url.rsplit("/", 1)[0] + f"/{name}"


def drop_postgres_database(admin_url: str, url: str) -> None:
    """Drop a database made by :func:`scratch_postgres_database`, sessions and all."""
    from sqlalchemy import create_engine, text

    admin = create_engine(admin_url, isolation_level="AUTOCOMMIT")
    try:
        with admin.connect() as connection:
            name = url.rsplit("/", 1)[1]
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    finally:
        admin.dispose()


def flush_redis(url: str) -> None:
    """Empty the Redis database at ``url`` (a broker's leftovers)."""
    import redis

    client = redis.Redis.from_url(url, socket_connect_timeout=2)
    try:
        client.flushdb()
    finally:
        client.close()
