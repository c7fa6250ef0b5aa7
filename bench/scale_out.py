"""Scale-out: a batch of sequences on PostgreSQL + Redis with 1, 2, ... workers.

For each worker count the script starts a fresh stack (``simknot api`` on a new PostgreSQL
database, a flushed Redis database as the broker, N ``simknot worker`` processes of one pool
process each: the harness of ``simknot.local``), registers the tasks, submits
``--sequences`` sequences at once (each with a seed of its own and ``reuse_baselines: false``,
so no sequence can reuse another's baseline, and ``concurrent_baseline: false``, so each job is
one process), and measures the wall time from the first submit until every sequence ended.
Prints one JSON document: per worker count the batch's wall time, each sequence's own wall time
and status, and the speed-up over one worker.

``python -m bench.scale_out --workers 1,2 --sequences 4``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

from simknot.local import (
    LocalSystem,
    drop_postgres_database,
    flush_redis,
    ready_task,
    scratch_postgres_database,
    wait_for,
)

POSTGRES_ADMIN_URL = os.environ.get(
    "SIMKNOT_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
REDIS_URL = os.environ.get("SIMKNOT_TEST_REDIS_URL", "redis://127.0.0.1:6379")

TASKS = (
    {"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"},
    {"name": "idp", "env_id": "InvertedDoublePendulum-v5"},
)
BROKER_DB = 11


def _environment(data_dir: Path, database: str, broker: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    return {**env, "SIMKNOT_DATA_DIR": str(data_dir), "SIMKNOT_DATABASE_URL": database,
            "SIMKNOT_BROKER_URL": broker}  # fmt: skip


def run_batch(workers: int, sequences: int, budget: Any, timeout: float) -> dict[str, Any]:
    """One fresh stack with ``workers`` workers; the batch's timings."""
    database = scratch_postgres_database(POSTGRES_ADMIN_URL, "simknot_scale")
    broker = f"{REDIS_URL}/{BROKER_DB}"
    flush_redis(broker)
    with tempfile.TemporaryDirectory() as tmp:
        data_dir = Path(tmp) / "data"
        data_dir.mkdir()
        system = LocalSystem(data_dir, _environment(data_dir, database, broker))
        try:
            system.start_api()
            for _ in range(workers):
                system.start_worker()
            with system.client() as client:
                task_ids = [ready_task(client, task) for task in TASKS]
                started = time.monotonic()
                ids = [_submit(client, task_ids, budget, seed) for seed in range(sequences)]
                done = wait_for(lambda: _all_ended(client, ids), timeout, every=1.0)
                wall = time.monotonic() - started
                if done is None:
                    raise SystemExit(f"the batch did not end in {timeout} s:\n{system.logs()}")
            return {"workers": workers, "wall_s": round(wall, 1), "sequences": done}
        finally:
            system.stop()
            drop_postgres_database(POSTGRES_ADMIN_URL, database)


def _submit(client: Any, task_ids: list[int], budget: Any, seed: int) -> int:
    body = {"name": f"scale-{seed}", "tasks": task_ids, "budget": budget, "seeds": [seed],
            "reuse_baselines": False, "concurrent_baseline": False}  # fmt: skip
    response = client.post("/sequences", json=body)
    assert response.status_code == 202, response.text
    sequence_id: int = response.json()["id"]
    return sequence_id


def _all_ended(client: Any, ids: list[int]) -> list[dict[str, Any]] | None:
    """Each sequence's status and wall time once every one ended (else ``None``)."""
    rows = []
    for sequence_id in ids:
        sequence = client.get(f"/sequences/{sequence_id}").json()
        if sequence["status"] not in ("succeeded", "failed", "cancelled"):
            return None
        job = client.get(f"/jobs/{sequence['job_id']}").json()
        rows.append({"id": sequence_id, "status": sequence["status"],
                     "job_seconds": _seconds(job["started_at"], job["finished_at"])})  # fmt: skip
    return rows


def _seconds(start: str | None, end: str | None) -> float | None:
    from datetime import datetime

    if start is None or end is None:
        return None
    return round((datetime.fromisoformat(end) - datetime.fromisoformat(start)).total_seconds(), 1)


def main() -> None:
    """Parse the arguments, run a batch per worker count, print the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", default="1,2", help="worker counts, comma-separated")
    parser.add_argument("--sequences", type=int, default=4, help="sequences per batch")
    parser.add_argument("--budget", default='{"profile": "smoke", "total_steps": 3000}')
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds per batch")
    args = parser.parse_args()
    budget = json.loads(args.budget) if args.budget.lstrip().startswith("{") else args.budget
    batches = [
        run_batch(int(n), args.sequences, budget, args.timeout) for n in args.workers.split(",")
    ]
    one = next((b["wall_s"] for b in batches if b["workers"] == 1), None)
    for batch in batches:
        batch["speedup_over_1"] = None if one is None else round(one / batch["wall_s"], 2)
    print(json.dumps({
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "config": {"sequences": args.sequences, "budget": budget, "backend": "postgresql + redis",
                   "tasks": [t["env_id"] for t in TASKS]},
        "batches": batches,
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
