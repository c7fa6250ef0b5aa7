"""Benchmark: the real HTTP service under load, on SQLite and on PostgreSQL + Redis.

For each variant the script starts ``uvicorn service.app:create_app --factory`` as a
subprocess on a fresh data directory (SQLite: embedded database and broker; PostgreSQL: a
fresh database on the local server and Redis db 9 as the broker), fills it over HTTP (a
knowledge base, a 6-task sequence whose job a fake worker starts, 6 entries and a full 6×6
similarity matrix, one run), then measures:

* ``get_job``: ``GET /api/v1/jobs/{id}`` from ``--concurrency`` keep-alive clients;
* ``get_similarity_matrix``: ``GET /api/v1/similarity-matrices/{id}``, the same way;
* ``ingest_metrics``: ``POST /api/v1/worker/runs/{id}/metrics`` batches of
  ``--batch-points`` points (distinct steps) from ``--ingest-clients`` clients.

Each phase runs 1 s of warm-up, then ``--seconds`` measured. The load generator is a small
HTTP/1.1 client on ``asyncio.open_connection`` (uvloop when installed), so the client side
stays cheap. Prints one JSON document on stdout (progress goes to stderr). Usage::

    python bench/api.py --seconds 10 --out bench/results/api/api.json
    python bench/api.py --variants sqlite --concurrency 64 --server-workers 2
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Awaitable, Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from simknot import local

ROOT = Path(__file__).resolve().parents[1]
POSTGRES_ADMIN_URL = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
REDIS_BROKER_URL = "redis://127.0.0.1:6379/9"
VARIANTS = ("sqlite", "postgresql")
ENV_IDS = (
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "Hopper-v5",
    "HalfCheetah-v5",
    "Walker2d-v5",
    "Ant-v5",
)
WARMUP_SECONDS = 1.0
READY_TIMEOUT_SECONDS = 60.0
GOALS = {"p99_ms": 50, "ingest_points_per_s": 20_000}


def log(message: str) -> None:
    print(f"[bench/api] {message}", file=sys.stderr, flush=True)


# ---- a minimal HTTP/1.1 keep-alive client ------------------------------------------------


class HttpError(Exception):
    """The connection broke or the server sent something this client cannot read."""


@dataclass
class Response:
    """A status code and a body."""

    status: int
    body: bytes

    def json(self) -> Any:
        """The body parsed as JSON."""
        return json.loads(self.body)


class RawClient:
    """One keep-alive HTTP/1.1 connection, one request at a time (reconnects when needed)."""

    def __init__(self, host: str, port: int, token: str | None = None) -> None:
        self.host = host
        self.port = port
        self.token = token
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None

    async def close(self) -> None:
        """Close the connection (if open)."""
        writer, self._reader, self._writer = self._writer, None, None
        if writer is not None:
            writer.close()
            with contextlib.suppress(OSError, ConnectionError):
                await writer.wait_closed()

    def head(
        self,
        method: str,
        path: str,
        payload: bytes | None = None,
        extra: dict[str, str] | None = None,
    ) -> bytes:
        """The request line and headers of a request (with ``payload``'s length)."""
        lines = [
            f"{method} {path} HTTP/1.1",
            f"Host: {self.host}:{self.port}",
            "Connection: keep-alive",
            "Accept: application/json",
        ]
        if self.token:
            lines.append(f"Authorization: Bearer {self.token}")
        if payload is not None:
            lines += ["Content-Type: application/json", f"Content-Length: {len(payload)}"]
        lines += [f"{name}: {value}" for name, value in (extra or {}).items()]
        return ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1")

    async def request(
        self,
        method: str,
        path: str,
        body: Any = None,
        headers: dict[str, str] | None = None,
    ) -> Response:
        """Send one request (``body`` as JSON) and read its response."""
        payload = None if body is None else json.dumps(body).encode()
        return await self.send(self.head(method, path, payload, headers), payload)

    async def send(self, head: bytes, payload: bytes | None = None) -> Response:
        """Send prepared head bytes (and a body) and read the response."""
        if self._writer is None:
            self._reader, self._writer = await asyncio.open_connection(self.host, self.port)
        assert self._reader is not None
        try:
            self._writer.write(head if payload is None else head + payload)
            await self._writer.drain()
            return await self._read_response(self._reader)
        except (OSError, ConnectionError, asyncio.IncompleteReadError, ValueError) as exc:
            await self.close()
            raise HttpError(f"{type(exc).__name__}: {exc}") from exc

    async def _read_response(self, reader: asyncio.StreamReader) -> Response:
        status_line = await reader.readuntil(b"\r\n")
        parts = status_line.split(b" ", 2)
        if len(parts) < 2 or not parts[0].startswith(b"HTTP/1."):
            raise HttpError(f"bad status line {status_line!r}")
        headers: dict[bytes, bytes] = {}
        while (line := await reader.readuntil(b"\r\n")) != b"\r\n":
            name, _, value = line.partition(b":")
            headers[name.strip().lower()] = value.strip()
        if headers.get(b"transfer-encoding", b"").lower() == b"chunked":
            body = await self._read_chunked(reader)
        else:
            body = await reader.readexactly(int(headers.get(b"content-length", b"0")))
        if headers.get(b"connection", b"").lower() == b"close":
            await self.close()
        return Response(int(parts[1]), body)

    @staticmethod
    async def _read_chunked(reader: asyncio.StreamReader) -> bytes:
        chunks = []
        while size := int((await reader.readuntil(b"\r\n")).split(b";")[0], 16):
            chunks.append(await reader.readexactly(size))
            await reader.readexactly(2)
        while await reader.readuntil(b"\r\n") != b"\r\n":  # trailers
            pass
        return b"".join(chunks)


def expect(response: Response, *statuses: int) -> Any:
    """The JSON body of a response, or an error naming what came back instead."""
    if response.status not in statuses:
        raise RuntimeError(f"expected {statuses}, got {response.status}: {response.body[:500]!r}")
    return response.json() if response.body else None


# ---- the server under test ---------------------------------------------------------------


@dataclass
class Server:
    """A running server and what the benchmark needs to talk to it."""

    port: int
    user_token: str
    worker_token: str
    process: subprocess.Popen[bytes]


def server_env(data_dir: Path, database_url: str | None, broker_url: str | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    env.update(SIMKNOT_DATA_DIR=str(data_dir), SIMKNOT_RUN_REAPER="false")
    if database_url:
        env["SIMKNOT_DATABASE_URL"] = database_url
    if broker_url:
        env["SIMKNOT_BROKER_URL"] = broker_url
    return env


def start_uvicorn(env: dict[str, str], port: int, workers: int) -> subprocess.Popen[bytes]:
    command = [
        sys.executable,
        "-m",
        "uvicorn",
        "service.app:create_app",
        "--factory",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--no-access-log",
        "--log-level",
        "warning",
    ]
    if workers > 1:
        command += ["--workers", str(workers)]
    return subprocess.Popen(command, cwd=ROOT, env=env, stdout=sys.stderr, stderr=sys.stderr)


def boot(env: dict[str, str], workers: int) -> tuple[subprocess.Popen[bytes], int]:
    """Start uvicorn on a free port and wait until it is ready; the process and its port."""
    port = local.free_port()
    process = start_uvicorn(env, port, workers)
    try:
        local.wait_ready(f"http://127.0.0.1:{port}", process, READY_TIMEOUT_SECONDS)
    except BaseException:
        local.stop(process)
        raise
    return process, port


def start_server(env: dict[str, str], data_dir: Path, workers: int) -> Server:
    """Start the server under test (the caller stops ``process``).

    With several workers, one single-process start first migrates the database and writes the
    tokens, so the workers do not race on either.
    """
    if workers > 1:
        local.stop(boot(env, 1)[0])
    process, port = boot(env, workers)
    try:
        return Server(
            port=port,
            user_token=(data_dir / "api-token").read_text().strip(),
            worker_token=(data_dir / "worker-token").read_text().strip(),
            process=process,
        )
    except BaseException:
        local.stop(process)
        raise


@contextlib.contextmanager
def running_server(variant: str, workers: int) -> Iterator[Server]:
    """A server on a fresh data dir (and database); everything is removed on the way out."""
    data_dir = Path(tempfile.mkdtemp(prefix=f"simknot-bench-{variant}-"))
    database_url = broker_url = None
    server: Server | None = None
    try:
        if variant == "postgresql":
            broker_url = REDIS_BROKER_URL
            local.flush_redis(broker_url)
            database_url = local.scratch_postgres_database(POSTGRES_ADMIN_URL, "simknot_bench")
        server = start_server(server_env(data_dir, database_url, broker_url), data_dir, workers)
        yield server
    finally:
        if server is not None:
            local.stop(server.process)
        if database_url:
            with contextlib.suppress(Exception):
                local.drop_postgres_database(POSTGRES_ADMIN_URL, database_url)
        if broker_url:
            with contextlib.suppress(Exception):
                local.flush_redis(broker_url)
        shutil.rmtree(data_dir, ignore_errors=True)


# ---- setup over HTTP ---------------------------------------------------------------------


@dataclass(frozen=True)
class Fixture:
    """Ids of what the setup made."""

    job_id: int
    matrix_id: int
    run_id: int


async def setup_data(server: Server) -> Fixture:
    """Knowledge base, 6-task sequence (job started), 6 entries, full matrix, one run."""
    user = RawClient("127.0.0.1", server.port, server.user_token)
    worker = RawClient("127.0.0.1", server.port, server.worker_token)
    try:
        kb = expect(await user.request("POST", "/api/v1/knowledge-bases", {"name": "bench"}), 201)
        tasks = [{"name": f"task-{i}", "env_id": env} for i, env in enumerate(ENV_IDS)]
        body = {"name": "bench", "knowledge_base_id": kb["id"], "tasks": tasks, "budget": "smoke"}
        created = expect(await user.request("POST", "/api/v1/sequences", body), 202)
        sequence = expect(await user.request("GET", f"/api/v1/sequences/{created['id']}"), 200)
        job_id = created["job_id"]
        path = f"/api/v1/worker/jobs/{job_id}/start"
        expect(await worker.request("POST", path, {"worker": "bench"}), 200)
        entry_ids = []
        for step in sequence["steps"]:
            entry = {"task_id": step["task_id"], "n_transitions": 1000, "final_return": 1.0}
            key = {"Idempotency-Key": f"bench-entry-{step['position']}"}
            path = f"/api/v1/worker/knowledge-bases/{kb['id']}/entries"
            entry_ids.append((expect(await worker.request("POST", path, entry, key), 201))["id"])
        for step in sequence["steps"]:
            row = {
                str(e): round(0.1 + 0.8 * ((step["position"] + j) % 6) / 5, 3)
                for j, e in enumerate(entry_ids)
            }
            path = f"/api/v1/worker/sequences/{created['id']}/steps/{step['position']}"
            expect(await worker.request("PATCH", path, {"similarity": row}), 200)
        matrix_id = created["similarity_matrix_id"]
        matrix = expect(await user.request("GET", f"/api/v1/similarity-matrices/{matrix_id}"), 200)
        values = matrix["values"]
        if len(values) != 6 or any(len(r) != 6 or None in r for r in values):
            raise RuntimeError(f"the similarity matrix is not a full 6×6: {values}")
        run = {"job_id": job_id, "name": "bench", "seed": 0}
        run_id = (expect(await worker.request("POST", "/api/v1/worker/runs", run), 201))["id"]
        return Fixture(job_id=job_id, matrix_id=matrix_id, run_id=run_id)
    finally:
        await user.close()
        await worker.close()


# ---- load phases -------------------------------------------------------------------------


@dataclass
class Tally:
    """What the clients of one phase saw."""

    latencies: list[float] = field(default_factory=list)
    seconds: float = 0.0
    client_cpu_seconds: float = 0.0
    """CPU time of this process (the load generator) during the phase."""
    errors: int = 0
    units: int = 0
    """Units of successful requests: requests, or metric points for ingestion."""
    first_error: str | None = None

    def error(self, what: str) -> None:
        """Count an error (and keep the first one's description)."""
        self.errors += 1
        self.first_error = self.first_error or what


Call = Callable[[RawClient], Awaitable[tuple[Response, int]]]
"""One request of a phase: the response and how many units it carried."""


async def client_loop(client: RawClient, call: Call, until: float, tally: Tally) -> None:
    while (start := time.perf_counter()) < until:
        try:
            response, units = await call(client)
        except HttpError as exc:
            tally.error(str(exc))
            continue
        tally.latencies.append(time.perf_counter() - start)
        if response.status == 200:
            tally.units += units
        else:
            tally.error(f"HTTP {response.status}: {response.body[:200]!r}")


async def run_phase(clients: list[RawClient], call: Call, seconds: float) -> Tally:
    tally = Tally()
    start, cpu = time.perf_counter(), time.process_time()
    await asyncio.gather(*(client_loop(c, call, start + seconds, tally) for c in clients))
    tally.seconds = time.perf_counter() - start
    tally.client_cpu_seconds = time.process_time() - cpu
    return tally


def phase_summary(tally: Tally) -> dict[str, Any]:
    return {
        "seconds": round(tally.seconds, 2),
        "errors": tally.errors,
        "first_error": tally.first_error,
        "client_cpu_cores": round(tally.client_cpu_seconds / tally.seconds, 3),
    }


async def measure(server: Server, token: str, n_clients: int, call: Call, seconds: float) -> Tally:
    """Warm up, then measure ``call`` from ``n_clients`` keep-alive connections."""
    clients = [RawClient("127.0.0.1", server.port, token) for _ in range(n_clients)]
    try:
        await run_phase(clients, call, WARMUP_SECONDS)
        return await run_phase(clients, call, seconds)
    finally:
        await asyncio.gather(*(c.close() for c in clients))


def latency_ms(latencies: list[float], *quantiles: int) -> dict[str, float | None]:
    if not latencies:
        return {f"p{q}_ms": None for q in quantiles} | {"max_ms": None}
    ms = np.asarray(latencies) * 1000.0
    out: dict[str, float | None] = {
        f"p{q}_ms": round(float(np.percentile(ms, q)), 2) for q in quantiles
    }
    out["max_ms"] = round(float(ms.max()), 2)
    return out


async def bench_get(server: Server, path: str, concurrency: int, seconds: float) -> dict[str, Any]:
    async def call(client: RawClient) -> tuple[Response, int]:
        return await client.send(head), 1

    head = RawClient("127.0.0.1", server.port, server.user_token).head("GET", path)
    tally = await measure(server, server.user_token, concurrency, call, seconds)
    return {
        "path": path,
        "requests": len(tally.latencies),
        "throughput_rps": round(tally.units / tally.seconds, 1),
        **latency_ms(tally.latencies, 50, 90, 99),
        **phase_summary(tally),
    }


async def bench_ingest(
    server: Server, run_id: int, clients: int, batch_points: int, seconds: float
) -> dict[str, Any]:
    next_step = 0
    values = json.dumps([round(float(v), 4) for v in np.sin(np.arange(batch_points) / 50.0)])
    path = f"/api/v1/worker/runs/{run_id}/metrics"

    async def call(client: RawClient) -> tuple[Response, int]:
        nonlocal next_step
        first, next_step = next_step, next_step + batch_points
        steps = json.dumps(list(range(first, first + batch_points)))
        payload = f'{{"series":[{{"key":"episode_return","steps":{steps},"values":{values}}}]}}'
        body = payload.encode()
        return await client.send(client.head("POST", path, body), body), batch_points

    tally = await measure(server, server.worker_token, clients, call, seconds)
    return {
        "path": path,
        "batches": len(tally.latencies),
        "batch_points": batch_points,
        "points": tally.units,
        "points_per_s": round(tally.units / tally.seconds, 1),
        **latency_ms(tally.latencies, 50, 99),
        **phase_summary(tally),
    }


# ---- driver ------------------------------------------------------------------------------


async def bench_variant(server: Server, args: argparse.Namespace) -> dict[str, Any]:
    fixture = await setup_data(server)
    log(f"  setup done: job {fixture.job_id}, matrix {fixture.matrix_id}, run {fixture.run_id}")
    out: dict[str, Any] = {}
    for name, path in (
        ("get_job", f"/api/v1/jobs/{fixture.job_id}"),
        ("get_similarity_matrix", f"/api/v1/similarity-matrices/{fixture.matrix_id}"),
    ):
        out[name] = await bench_get(server, path, args.concurrency, args.seconds)
        log(f"  {name}: {out[name]['throughput_rps']} req/s, p99 {out[name]['p99_ms']} ms")
    out["ingest_metrics"] = await bench_ingest(
        server, fixture.run_id, args.ingest_clients, args.batch_points, args.seconds
    )
    log(f"  ingest_metrics: {out['ingest_metrics']['points_per_s']} points/s")
    return out


def event_loop_runner() -> asyncio.Runner:
    try:
        import uvloop
    except ImportError:
        return asyncio.Runner()
    return asyncio.Runner(loop_factory=uvloop.new_event_loop)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated")
    parser.add_argument("--seconds", type=float, default=10.0, help="measured seconds per phase")
    parser.add_argument("--concurrency", type=int, default=32, help="clients of the GET phases")
    parser.add_argument("--batch-points", type=int, default=5000, help="points per metric batch")
    parser.add_argument("--ingest-clients", type=int, default=4, help="clients posting metrics")
    parser.add_argument("--server-workers", type=int, default=1, help="uvicorn --workers")
    parser.add_argument("--out", type=Path, help="also write the JSON document here")
    args = parser.parse_args(argv)
    args.variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = set(args.variants) - set(VARIANTS)
    if unknown:
        parser.error(f"unknown variants {sorted(unknown)}; use {', '.join(VARIANTS)}")
    return args


def interrupt_on_sigterm() -> None:
    """Make ``kill`` clean up like Ctrl-C does (``KeyboardInterrupt`` runs the finally blocks)."""

    def handler(_signum: int, frame: Any) -> None:
        on_sigint = signal.getsignal(signal.SIGINT)
        if not callable(on_sigint):  # SIGINT ignored (a background job): interrupt anyway
            raise KeyboardInterrupt
        on_sigint(signal.SIGINT, frame)  # asyncio.Runner's handler cancels the main task

    signal.signal(signal.SIGTERM, handler)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    interrupt_on_sigterm()
    results: dict[str, Any] = {}
    for variant in args.variants:
        log(f"{variant}: starting the server")
        with running_server(variant, args.server_workers) as server, event_loop_runner() as runner:
            results[variant] = runner.run(bench_variant(server, args))
    document = {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "config": {
            "seconds": args.seconds,
            "warmup_seconds": WARMUP_SECONDS,
            "concurrency": args.concurrency,
            "batch_points": args.batch_points,
            "ingest_clients": args.ingest_clients,
            "server_workers": args.server_workers,
            "sequence_tasks": list(ENV_IDS),
        },
        "variants": results,
        "goals": GOALS,
    }
    text = json.dumps(document, indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        log("interrupted; the server and its data are cleaned up")
        sys.exit(130)
