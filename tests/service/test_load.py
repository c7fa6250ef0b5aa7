"""Load and fault test: heavy reads must not hold up a real API process's event loop.

``uvicorn service.app:create_app`` runs in a subprocess on the embedded SQLite defaults. 500
mixed reads (raw and downsampled pages of a long metric series, a heatmap, JSON and CSV
matrices, 304 revalidations, expected 404s and 422s, and a few requests the client abandons
mid-flight) go out from 32 connections while a fake worker keeps posting metric batches over
the worker API and a probe times ``GET /livez``. Every read must answer 2xx/304 or its
expected 4xx, never 5xx; every batch must be stored; ``/livez`` p99 must stay under 200 ms.

``SIMKNOT_TEST_API_ROOT`` starts the API from another checkout instead (to check that this
test fails on a tree whose reads run on the event loop).
"""

from __future__ import annotations

import asyncio
import contextlib
import http.client
import itertools
import os
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

ROOT = Path(os.environ.get("SIMKNOT_TEST_API_ROOT") or Path(__file__).resolve().parents[2])
API = "/api/v1"
READS = 500
CONCURRENCY = 32
LIVEZ_P99_SECONDS = 0.2
SERIES_POINTS = 30_000
MATRIX_SIDE = 24
INGEST_POINTS = 200
ABANDON_EVERY = 25
"""One raw-page read in this many is abandoned by the client after 5 ms (a disconnect)."""
READ_TIMEOUT = 20.0
LOAD_DEADLINE = 60.0
"""Seconds the 500 reads may take in all (they take about 15 on 2 busy cores)."""

pytestmark = pytest.mark.slow


# ---- the server ---------------------------------------------------------------------------


@dataclass
class Server:
    """A running API process and the tokens it wrote."""

    url: str
    user: dict[str, str]
    worker: dict[str, str]
    process: subprocess.Popen[bytes]
    log: Path

    def client(self, worker: bool = False) -> httpx.Client:
        """A client with the user (or worker) token."""
        headers = self.worker if worker else self.user
        return httpx.Client(base_url=self.url, headers=headers, timeout=60)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def _wait_ready(url: str, process: subprocess.Popen[bytes], log: Path) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        assert process.poll() is None, log.read_text()
        try:
            if httpx.get(f"{url}/readyz", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"the API was not ready in 60 s:\n{log.read_text()}")


@contextlib.contextmanager
def running_api(data_dir: Path) -> Iterator[Server]:
    """``uvicorn service.app:create_app --factory`` on SQLite in ``data_dir``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    env.update(SIMKNOT_DATA_DIR=str(data_dir), SIMKNOT_RUN_REAPER="false")
    port = _free_port()
    data_dir.mkdir(parents=True, exist_ok=True)
    log = data_dir / "api.log"
    command = [sys.executable, "-m", "uvicorn", "service.app:create_app", "--factory"]
    command += ["--host", "127.0.0.1", "--port", str(port), "--no-access-log"]
    # uvicorn closes a connection idle for 5 s by default; a client that sends on it at that
    # moment gets "Server disconnected" (the keep-alive race, encode/httpx#2487), which is not
    # what this test measures.
    command += ["--timeout-keep-alive", "60"]
    with log.open("ab") as out:
        process = subprocess.Popen(command, cwd=ROOT, env=env, stdout=out, stderr=out)
    url = f"http://127.0.0.1:{port}"
    try:
        _wait_ready(url, process, log)
        tokens = {
            role: {"Authorization": f"Bearer {(data_dir / name).read_text().strip()}"}
            for role, name in (("user", "api-token"), ("worker", "worker-token"))
        }
        yield Server(url, tokens["user"], tokens["worker"], process, log)
    finally:
        process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture
def server(tmp_path: Path) -> Iterator[Server]:
    """A real API process on SQLite in ``tmp_path``."""
    with running_api(tmp_path / "data") as running:
        yield running


# ---- what the reads read ------------------------------------------------------------------


@dataclass
class World:
    """Ids and validators the reads use."""

    job_id: int
    run_id: int
    matrix_id: int
    cursor: str | None
    png_etag: str | None


def _ok(response: httpx.Response, status: int = 200) -> Any:
    assert response.status_code == status, response.text
    return response.json()


def _curve(start: int, n: int) -> dict[str, Any]:
    steps = np.arange(start, start + n)
    values = np.round(100 * np.sin(steps / 3000) + np.cos(steps / 7), 4)
    return {"key": "episode_return", "steps": steps.tolist(), "values": values.tolist()}


def _fill_run(user: httpx.Client, worker: httpx.Client) -> tuple[int, int]:
    task = {"name": "load", "env_id": "InvertedPendulum-v5"}
    sequence = _ok(user.post(f"{API}/sequences", json={"name": "load", "tasks": [task]}), 202)
    job_id = sequence["job_id"]
    _ok(worker.post(f"{API}/worker/jobs/{job_id}/start", json={"worker": "load"}))
    run = {"job_id": job_id, "name": "load", "seed": 0}
    run_id = _ok(worker.post(f"{API}/worker/runs", json=run), 201)["id"]
    for start in range(0, SERIES_POINTS, 10_000):
        body = {"series": [_curve(start, 10_000)]}
        _ok(worker.post(f"{API}/worker/runs/{run_id}/metrics", json=body))
    return job_id, run_id


def _fill_matrix(user: httpx.Client, worker: httpx.Client) -> int:
    """A sequence's MATRIX_SIDE × MATRIX_SIDE matrix, each row written as a step's similarity."""
    task = {"name": "load-entries", "env_id": "InvertedPendulum-v5"}
    task_id = _ok(user.post(f"{API}/tasks", json=task), 201)["id"]
    body = {"name": "load-matrix", "tasks": [task_id] * MATRIX_SIDE}
    sequence = _ok(user.post(f"{API}/sequences", json=body), 202)
    _ok(worker.post(f"{API}/worker/jobs/{sequence['job_id']}/start", json={"worker": "load"}))
    entry = {"task_id": task_id, "n_transitions": 1000, "final_return": 1.0}
    entries = [
        _ok(
            worker.post(
                f"{API}/worker/knowledge-bases/{sequence['knowledge_base_id']}/entries",
                json=entry,
                headers={"Idempotency-Key": f"load-{i}"},
            ),
            201,
        )["id"]
        for i in range(MATRIX_SIDE)
    ]
    for i in range(MATRIX_SIDE):
        similarity = {str(e): ((i * 7 + j * 3) % 50) / 50 for j, e in enumerate(entries)}
        step = f"{API}/worker/sequences/{sequence['id']}/steps/{i}"
        _ok(worker.patch(step, json={"similarity": similarity}))
    matrix_id: int = sequence["similarity_matrix_id"]
    return matrix_id


def _fill(server: Server) -> World:
    with server.client() as user, server.client(worker=True) as worker:
        job_id, run_id = _fill_run(user, worker)
        matrix_id = _fill_matrix(user, worker)
        page = _ok(user.get(f"{API}/runs/{run_id}/metrics", params={"limit": 1000}))
        png = user.get(f"{API}/similarity-matrices/{matrix_id}", params={"format": "png"})
        assert png.status_code == 200, png.text
    return World(job_id, run_id, matrix_id, page.get("next_cursor"), png.headers.get("etag"))


# ---- the load -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Read:
    """One kind of read: where, with which headers, and the statuses it may answer."""

    name: str
    path: str
    expected: frozenset[int]
    headers: dict[str, str] = field(default_factory=dict)


def _mix(world: World) -> list[Read]:
    metrics = f"{API}/runs/{world.run_id}/metrics"
    matrix = f"{API}/similarity-matrices/{world.matrix_id}"
    ok, revalidated = frozenset({200}), frozenset({304})
    return [
        Read("metrics raw page", metrics, ok),
        Read("metrics downsampled", f"{metrics}?max_points=1000", ok),
        Read("metrics next page", f"{metrics}?limit=5000&cursor={world.cursor}", ok),
        Read("metrics small page", f"{metrics}?key=episode_return&limit=100", ok),
        Read("heatmap", f"{matrix}?format=png", ok),
        Read(
            "heatmap revalidated",
            matrix,
            revalidated,
            {"Accept": "image/png", "If-None-Match": world.png_etag or "none"},
        ),
        Read("matrix json", matrix, ok),
        Read("matrix csv", matrix, ok, {"Accept": "text/csv"}),
        Read("run", f"{API}/runs/{world.run_id}", ok),
        Read("runs", f"{API}/runs?job_id={world.job_id}", ok),
        Read("job", f"{API}/jobs/{world.job_id}", ok),
        Read("unknown key", f"{metrics}?key=nope", frozenset({404})),
        Read("unknown run", f"{API}/runs/987654/metrics", frozenset({404})),
        Read("bad max_points", f"{metrics}?max_points=1", frozenset({422})),
        Read("max_points with cursor", f"{metrics}?max_points=50&cursor=x", frozenset({422})),
        Read("unknown matrix", f"{API}/similarity-matrices/987654?format=png", frozenset({404})),
    ]


async def _read(client: httpx.AsyncClient, read: Read, abandon: bool) -> int | str:
    """One read's status code, ``"abandoned"`` if the client gave up on purpose, or its error."""
    timeout = httpx.Timeout(READ_TIMEOUT, read=0.005) if abandon else READ_TIMEOUT
    try:
        response = await client.get(read.path, headers=read.headers, timeout=timeout)
    except httpx.TimeoutException:
        return "abandoned" if abandon else "timed out"
    except httpx.TransportError as error:  # reported with the other outcomes, not as a crash
        return f"{type(error).__name__}: {error}"
    return response.status_code


async def _load(server: Server, world: World) -> list[tuple[Read, int | str]]:
    mix = _mix(world)
    reads = list(itertools.islice(itertools.cycle(mix), READS))
    queue: asyncio.Queue[tuple[int, Read]] = asyncio.Queue()
    for index, read in enumerate(reads):
        queue.put_nowait((index, read))
    results: list[tuple[Read, int | str]] = []
    limits = httpx.Limits(max_connections=CONCURRENCY, max_keepalive_connections=CONCURRENCY)

    async def reader(client: httpx.AsyncClient) -> None:
        while not queue.empty():
            index, read = queue.get_nowait()
            abandon = read.name == "metrics raw page" and index % ABANDON_EVERY == 0
            results.append((read, await _read(client, read, abandon)))

    async with httpx.AsyncClient(base_url=server.url, headers=server.user, limits=limits) as c:
        readers = asyncio.gather(*(reader(c) for _ in range(CONCURRENCY)))
        with contextlib.suppress(TimeoutError):  # the missing reads fail the test
            await asyncio.wait_for(readers, LOAD_DEADLINE)
    return results


class Background(threading.Thread):
    """A loop in a thread until ``stop`` is set."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.stop = threading.Event()
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            while not self.stop.is_set():
                self.once()
        except BaseException as exc:  # reported by the test
            self.error = exc

    def once(self) -> None:
        raise NotImplementedError


class LivezProbe(Background):
    """``GET /livez`` every 20 ms on its own connection; the latencies."""

    def __init__(self, port: int) -> None:
        super().__init__()
        self.connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        self.latencies: list[float] = []

    def once(self) -> None:
        start = time.perf_counter()
        self.connection.request("GET", "/livez")
        response = self.connection.getresponse()
        response.read()
        assert response.status == 200, response.status
        self.latencies.append(time.perf_counter() - start)
        time.sleep(0.02)


class Ingest(Background):
    """A fake worker posting ``INGEST_POINTS``-point batches after the series' last step."""

    def __init__(self, server: Server, run_id: int) -> None:
        super().__init__()
        self.client = server.client(worker=True)
        self.client.timeout = httpx.Timeout(READ_TIMEOUT)
        self.path = f"{API}/worker/runs/{run_id}/metrics"
        self.next_step = SERIES_POINTS
        self.statuses: Counter[int] = Counter()

    def once(self) -> None:
        body = {"series": [_curve(self.next_step, INGEST_POINTS)]}
        self.statuses[self.client.post(self.path, json=body).status_code] += 1
        self.next_step += INGEST_POINTS
        time.sleep(0.05)


def _p99(latencies: list[float]) -> float:
    return float(np.percentile(latencies, 99)) if latencies else float("inf")


def test_heavy_reads_do_not_hold_up_the_event_loop(server: Server) -> None:
    world = _fill(server)
    probe = LivezProbe(int(server.url.rsplit(":", 1)[1]))
    ingest = Ingest(server, world.run_id)
    probe.start()
    ingest.start()
    started = time.perf_counter()
    try:
        results = asyncio.run(_load(server, world))
    finally:
        probe.stop.set()
        ingest.stop.set()
        probe.join(timeout=30)
        ingest.join(timeout=30)
        ingest.client.close()
    seconds = time.perf_counter() - started

    outcomes = Counter((read.name, status) for read, status in results)
    unexpected = Counter(
        (read.name, status)
        for read, status in results
        if status != "abandoned" and status not in read.expected
    )
    server_errors = {k: n for k, n in outcomes.items() if isinstance(k[1], int) and k[1] >= 500}
    p99 = _p99(probe.latencies)
    report = (
        f"{len(results)} reads in {seconds:.1f} s; /livez p99 {p99 * 1000:.0f} ms, max "
        f"{max(probe.latencies, default=0) * 1000:.0f} ms over {len(probe.latencies)} probes; "
        f"ingest {dict(ingest.statuses)}; outcomes {dict(outcomes)}"
    )
    print(report)
    assert probe.error is None and ingest.error is None, (probe.error, ingest.error, report)
    assert len(results) == READS, report
    assert not server_errors, report
    assert not unexpected, (unexpected, report)
    assert set(ingest.statuses) == {200}, report
    assert len(probe.latencies) >= 20, report
    assert p99 < LIVEZ_P99_SECONDS, report
    assert "Traceback" not in server.log.read_text(), server.log.read_text()[-4000:]
    with server.client() as user:  # nothing was lost while the reads ran
        body = _ok(user.get(f"{API}/runs/{world.run_id}/metrics", params={"limit": 1}))
        stored = SERIES_POINTS + INGEST_POINTS * sum(ingest.statuses.values())
        assert body["total_points"] == stored, report
