"""Workers starting together on a fresh embedded broker: how many crash creating the queues?

Each trial makes a fresh SQLite broker (tables, no queues), then starts ``--processes``
processes at once (a barrier releases them together); each opens a channel and declares the
worker's queues, as ``simknot worker`` does when it starts. A process that raises counts as a
crash. The reference is kombu's own SQLAlchemy transport on the same trials; the measured one
is ``workers.broker.FastPollingSQLTransport`` (its channel lets the loser of an insert race
use the winner's row).

Prints one JSON document. ``python -m bench.broker_queue_race --trials 15 --processes 6``
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import tempfile
import time
from pathlib import Path
from typing import Any

from kombu import Connection
from kombu.transport.sqlalchemy import Transport as KombuSQLAlchemyTransport

from contract.jobs import QUEUE_NAMES
from workers.broker import FastPollingSQLTransport
from workers.core.run_info import package_versions

TRANSPORTS: dict[str, type] = {
    "kombu_reference": KombuSQLAlchemyTransport,
    "simknot": FastPollingSQLTransport,
}


def declare_worker_queues(url: str, transport: str, start: Any, crashed: Any) -> None:
    """One starting worker: wait for the others, declare every queue; record a crash."""
    start.wait()
    try:
        with Connection(url, transport=TRANSPORTS[transport]) as connection:
            channel = connection.channel()
            for queue in QUEUE_NAMES:
                channel._new_queue(queue)
    except Exception:  # what killed the worker at start-up: counted, not re-raised
        crashed.put(1)


def fresh_broker(folder: Path) -> str:
    """A SQLite broker with kombu's tables and no queue rows yet; its URL."""
    url = f"sqlite:///{folder / 'broker.sqlite'}"
    with Connection(url, transport=KombuSQLAlchemyTransport) as connection:
        connection.channel().session  # noqa: B018 (opening the session creates the tables)
    return url


def crashes(transport: str, trials: int, processes: int) -> list[int]:
    """Crashed processes in each trial of ``processes`` workers starting together."""
    context = multiprocessing.get_context("fork")
    counts = []
    for _ in range(trials):
        with tempfile.TemporaryDirectory() as folder:
            url = fresh_broker(Path(folder))
            start, crashed = context.Barrier(processes), context.SimpleQueue()
            workers = [
                context.Process(target=declare_worker_queues, args=(url, transport, start, crashed))
                for _ in range(processes)
            ]
            for worker in workers:
                worker.start()
            for worker in workers:
                worker.join()
            count = 0
            while not crashed.empty():
                count += crashed.get()
            counts.append(count)
    return counts


def measure(trials: int, processes: int) -> dict[str, Any]:
    """Both transports on the same number of trials, the reference first."""
    started = time.perf_counter()
    per_trial = {name: crashes(name, trials, processes) for name in TRANSPORTS}
    return {
        "trials": trials,
        "processes_per_trial": processes,
        "queues": list(QUEUE_NAMES),
        "crashed_per_trial": per_trial,
        "crashed_total": {name: sum(counts) for name, counts in per_trial.items()},
        "starts_total": trials * processes,
        "wall_s": round(time.perf_counter() - started, 1),
        "versions": package_versions(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=15)
    parser.add_argument("--processes", type=int, default=6)
    args = parser.parse_args()
    print(json.dumps(measure(args.trials, args.processes), indent=2))


if __name__ == "__main__":
    main()
