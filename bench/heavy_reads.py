"""Benchmark: heavy reads against a real server, and what they do to the event loop.

Starts ``uvicorn service.app:create_app --factory`` (single process, SQLite by default, or
PostgreSQL + Redis) from ``--root`` (this checkout by default; point it at a copy of an older
tree to measure "before"), fills it over HTTP (one run with a ``--points``-point series, an
``--matrix`` × ``--matrix`` similarity matrix), then measures:

* ``livez_idle``: ``GET /livez`` one at a time;
* ``metrics_default`` / ``metrics_max_points``: ``GET /api/v1/runs/{id}/metrics`` without
  parameters and with ``?max_points=1000``: seconds and bytes (median of 3);
* ``livez_under_metrics``: ``/livez`` every 10 ms while ``--in-flight`` clients loop on the
  default metrics read;
* ``png``: the matrix as a PNG heatmap, first (rendered) and second time, and the server's
  resident memory before and its peak after;
* ``livez_under_png``: ``/livez`` while ``--in-flight`` clients loop on the PNG.

Prints one JSON document on stdout. Usage::

    python bench/heavy_reads.py --out bench/results/heavy_reads/heavy_reads.json
    python bench/heavy_reads.py --root /tmp/simknot_before --variants sqlite
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench import api
from bench.api import (
    POSTGRES_ADMIN_URL,
    READY_TIMEOUT_SECONDS,
    REDIS_BROKER_URL,
    RawClient,
    Response,
    event_loop_runner,
    expect,
    latency_ms,
    log,
    server_env,
)
from simknot import local

ROOT = Path(__file__).resolve().parents[1]
BATCH = 100_000
"""Points per ingestion batch (the default ``SIMKNOT_MAX_METRIC_POINTS``)."""


@dataclass
class Server(api.Server):
    """``bench.api``'s running server, with keep-alive clients and its memory use."""

    def client(self, worker: bool = False) -> RawClient:
        """A keep-alive client with the user (or worker) token."""
        token = self.worker_token if worker else self.user_token
        return RawClient("127.0.0.1", self.port, token)

    def memory_kib(self) -> dict[str, int]:
        """The server's resident memory now (``VmRSS``) and at its peak (``VmHWM``)."""
        fields: dict[str, int] = {}
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            name, _, value = line.partition(":")
            if name in ("VmRSS", "VmHWM"):
                fields[name] = int(value.split()[0])
        return fields


@contextlib.contextmanager
def running_server(root: Path, variant: str) -> Iterator[Server]:
    """A single-process server started from ``root`` on a fresh data dir (and database)."""
    data_dir = Path(tempfile.mkdtemp(prefix=f"simknot-heavy-{variant}-"))
    database_url = broker_url = None
    process = None
    try:
        if variant == "postgresql":
            broker_url = REDIS_BROKER_URL
            local.flush_redis(broker_url)
            database_url = local.scratch_postgres_database(POSTGRES_ADMIN_URL, "simknot_bench")
        env = server_env(data_dir, database_url, broker_url)
        port = local.free_port()
        command = [sys.executable, "-m", "uvicorn", "service.app:create_app", "--factory"]
        command += ["--port", str(port), "--no-access-log", "--log-level", "warning"]
        process = subprocess.Popen(command, cwd=root, env=env, stdout=sys.stderr)
        local.wait_ready(f"http://127.0.0.1:{port}", process, READY_TIMEOUT_SECONDS)
        yield Server(
            port=port,
            user_token=(data_dir / "api-token").read_text().strip(),
            worker_token=(data_dir / "worker-token").read_text().strip(),
            process=process,
        )
    finally:
        if process is not None:
            local.stop(process)
        if database_url:
            with contextlib.suppress(Exception):
                local.drop_postgres_database(POSTGRES_ADMIN_URL, database_url)
        if broker_url:
            with contextlib.suppress(Exception):
                local.flush_redis(broker_url)
        shutil.rmtree(data_dir, ignore_errors=True)


# ---- setup over HTTP ---------------------------------------------------------------------


async def fill_run(user: RawClient, worker: RawClient, points: int) -> int:
    """A sequence's job started by a fake worker, one run, ``points`` points; the run id."""
    task = {"name": "curve", "env_id": "InvertedPendulum-v5"}
    body = {"name": "heavy", "tasks": [task], "budget": "smoke"}
    created = expect(await user.request("POST", "/api/v1/sequences", body), 202)
    job_id = created["job_id"]
    path = f"/api/v1/worker/jobs/{job_id}/start"
    expect(await worker.request("POST", path, {"worker": "bench"}), 200)
    run = {"job_id": job_id, "name": "heavy", "seed": 0}
    run_id: int = expect(await worker.request("POST", "/api/v1/worker/runs", run), 201)["id"]
    rng = np.random.default_rng(0)
    for start in range(0, points, BATCH):
        steps = list(range(start, min(start + BATCH, points)))
        values = [round(float(v), 4) for v in np.sin(np.asarray(steps) / 5000) * 100]
        values = [v + round(float(rng.normal()), 3) for v in values]
        series = {"key": "episode_return", "steps": steps, "values": values}
        path = f"/api/v1/worker/runs/{run_id}/metrics"
        expect(await worker.request("POST", path, {"series": [series]}), 200)
    return run_id


async def fill_matrix(user: RawClient, worker: RawClient, size: int) -> int:
    """A ``size`` × ``size`` matrix over ``size`` entries of one knowledge base; its id."""
    kb = expect(await user.request("POST", "/api/v1/knowledge-bases", {"name": "heavy"}), 201)
    task = {"name": "matrix-task", "env_id": "InvertedPendulum-v5"}
    task_id = expect(await user.request("POST", "/api/v1/tasks", task), 201)["id"]
    entry_ids = []
    for i in range(size):
        entry = {"task_id": task_id, "n_transitions": 1000, "final_return": 1.0}
        key = {"Idempotency-Key": f"heavy-entry-{i}"}
        path = f"/api/v1/worker/knowledge-bases/{kb['id']}/entries"
        entry_ids.append(expect(await worker.request("POST", path, entry, key), 201)["id"])
    key = {"Idempotency-Key": "heavy-matrix"}
    body = {"name": f"heavy {size}x{size}"}
    matrix_id: int = expect(
        await worker.request("POST", "/api/v1/worker/similarity-matrices", body, key), 201
    )["id"]
    for i in range(size):
        values = {str(e): round(((i * 7 + j * 3) % 50) / 50, 3) for j, e in enumerate(entry_ids)}
        row = {"label": f"target {i}", "values": values}
        path = f"/api/v1/worker/similarity-matrices/{matrix_id}/rows/{i}"
        expect(await worker.request("PUT", path, row), 200)
    return matrix_id


async def filled(server: Server, fill: Any, size: int) -> int:
    """Run ``fill`` on fresh connections (an idle keep-alive one may have been closed)."""
    user, worker = server.client(), server.client(worker=True)
    try:
        result: int = await fill(user, worker, size)
        return result
    finally:
        await user.close()
        await worker.close()


# ---- measurements ------------------------------------------------------------------------


async def timed(client: RawClient, path: str, headers: dict[str, str] | None = None) -> Any:
    """Seconds, status and bytes of one GET."""
    start = time.perf_counter()
    response: Response = await client.request("GET", path, headers=headers)
    return time.perf_counter() - start, response.status, len(response.body)


async def median_of(server: Server, path: str, times: int = 3) -> dict[str, Any]:
    """Median seconds of ``times`` sequential GETs, with the last status and size."""
    client = server.client()
    try:
        runs = [await timed(client, path) for _ in range(times)]
    finally:
        await client.close()
    return {
        "path": path,
        "status": runs[-1][1],
        "bytes": runs[-1][2],
        "seconds": round(statistics.median(r[0] for r in runs), 4),
    }


async def livez_probe(server: Server, until: float, every: float = 0.01) -> list[float]:
    """Latencies of ``/livez`` sent every ``every`` seconds until ``until``."""
    client = RawClient("127.0.0.1", server.port)
    latencies = []
    try:
        while time.perf_counter() < until:
            seconds, status, _ = await timed(client, "/livez")
            if status == 200:
                latencies.append(seconds)
            await asyncio.sleep(every)
    finally:
        await client.close()
    return latencies


async def loop_reads(
    server: Server, path: str, until: float, headers: dict[str, str] | None
) -> list[int]:
    """GET ``path`` back to back until ``until``; the statuses seen."""
    client = server.client()
    statuses = []
    try:
        while time.perf_counter() < until:
            statuses.append((await timed(client, path, headers))[1])
    finally:
        await client.close()
    return statuses


async def livez_under(
    server: Server, path: str, clients: int, seconds: float, headers: dict[str, str] | None = None
) -> dict[str, Any]:
    """``/livez`` latency while ``clients`` loop on ``path``."""
    until = time.perf_counter() + seconds
    loads = [loop_reads(server, path, until, headers) for _ in range(clients)]
    probe, *statuses = await asyncio.gather(livez_probe(server, until + 0.5), *loads)
    seen = [s for client in statuses for s in client]
    return {
        "path": path,
        "in_flight": clients,
        "reads": len(seen),
        "statuses": sorted(set(seen)),
        "livez": {"requests": len(probe), **latency_ms(probe, 50, 99)},
    }


async def png(server: Server, matrix_id: int) -> dict[str, Any]:
    """The PNG heatmap: first, second and changed read, and the server's memory around them.

    The first read in a process also imports matplotlib; the changed one (after a row is
    written again) draws a new version.
    """
    client, worker = server.client(), server.client(worker=True)
    path = f"/api/v1/similarity-matrices/{matrix_id}?format=png"
    before = server.memory_kib()
    try:
        first = await timed(client, path)
        after = server.memory_kib()
        second = await timed(client, path)
        matrix = expect(
            await client.request("GET", f"/api/v1/similarity-matrices/{matrix_id}"), 200
        )
        values = {str(c["entry_id"]): 0.5 for c in matrix["columns"]}
        row = f"/api/v1/worker/similarity-matrices/{matrix_id}/rows/0"
        expect(await worker.request("PUT", row, {"label": "target 0", "values": values}), 200)
        changed = await timed(client, path)
    finally:
        await client.close()
        await worker.close()
    return {
        "path": path,
        "status": first[1],
        "bytes": first[2],
        "first_seconds": round(first[0], 4),
        "second_seconds": round(second[0], 4),
        "changed_seconds": round(changed[0], 4),
        "rss_before_mib": round(before["VmRSS"] / 1024, 1),
        "peak_rss_after_mib": round(after["VmHWM"] / 1024, 1),
        "peak_growth_mib": round((after["VmHWM"] - before["VmHWM"]) / 1024, 1),
    }


async def bench_variant(server: Server, args: argparse.Namespace) -> dict[str, Any]:
    run_id = await filled(server, fill_run, args.points)
    matrix_id = await filled(server, fill_matrix, args.matrix)
    log(f"  filled: run {run_id} ({args.points} points), matrix {matrix_id}")
    idle = await livez_probe(server, time.perf_counter() + 2.0)
    metrics = f"/api/v1/runs/{run_id}/metrics"
    out: dict[str, Any] = {"livez_idle": {"requests": len(idle), **latency_ms(idle, 50, 99)}}
    out["metrics_default"] = await median_of(server, metrics)
    out["metrics_max_points"] = await median_of(server, f"{metrics}?max_points=1000")
    out["livez_under_metrics"] = await livez_under(server, metrics, args.in_flight, args.seconds)
    log(f"  metrics: {out['metrics_default']}")
    out["png"] = await png(server, matrix_id)
    log(f"  png: {out['png']}")
    png_path = f"/api/v1/similarity-matrices/{matrix_id}?format=png"
    out["livez_under_png"] = await livez_under(server, png_path, args.in_flight, args.seconds)
    return out


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", type=Path, default=ROOT, help="tree to start the server from")
    parser.add_argument("--variants", default="sqlite", help="comma-separated: sqlite,postgresql")
    parser.add_argument("--points", type=int, default=250_000, help="points of the series")
    parser.add_argument("--matrix", type=int, default=60, help="rows and columns of the matrix")
    parser.add_argument("--in-flight", type=int, default=4, help="clients looping on a read")
    parser.add_argument("--seconds", type=float, default=5.0, help="seconds per livez phase")
    parser.add_argument("--out", type=Path, help="also write the JSON document here")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    results: dict[str, Any] = {}
    for variant in [v.strip() for v in args.variants.split(",") if v.strip()]:
        log(f"{variant}: starting the server from {args.root}")
        with running_server(args.root, variant) as server, event_loop_runner() as runner:
            results[variant] = runner.run(bench_variant(server, args))
    config = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
    text = json.dumps({"config": config, "variants": results}, indent=2)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
