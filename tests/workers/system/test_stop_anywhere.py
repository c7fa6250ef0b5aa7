"""Every job stoppable (issue #13): a cancel, or SIGTERM to ``serve``, during an evaluation
whose episodes take minutes: the worker is free (or gone) within seconds.

The task's episodes are as long as the service allows (Pendulum never terminates), and the
budget asks for 20 evaluation episodes, all run in the evaluation at step 0: without a stop
check inside the episodes, that evaluation alone keeps the worker for minutes.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import subprocess
import time
from pathlib import Path

import httpx
import pytest

from simknot.local import SIMKNOT, LocalSystem, free_port, ready_task, wait_for
from tests.workers.system.conftest import FAST

pytestmark = pytest.mark.slow

LONG_EPISODES = {"name": "pendulum-long", "env_id": "Pendulum-v1",
                 "env_kwargs": {"max_episode_steps": 100_000}}  # fmt: skip
"""The longest episodes the service accepts (it caps ``max_episode_steps``)."""
LONG_EVALUATION = {"profile": "smoke", "eval_episodes": 20}  # ~2M env steps at step 0


def _evaluating_train_job(client: httpx.Client, task_id: int) -> int:
    """A ``train`` job, once its worker reports it in its first (endless) evaluation."""
    body = {"kind": "train", "task_id": task_id, "budget": LONG_EVALUATION, "seeds": [0]}
    response = client.post("/jobs", json=body)
    assert response.status_code == 202, response.text
    job_id: int = response.json()["id"]

    def evaluating() -> bool:
        job = client.get(f"/jobs/{job_id}").json()
        return job["status"] == "running" and job["phase"] == "training"

    assert wait_for(evaluating, 120), client.get(f"/jobs/{job_id}").json()
    return job_id


def test_a_cancel_inside_a_long_evaluation_frees_the_worker(system: LocalSystem) -> None:
    with system.client() as client:
        task_id = ready_task(client, LONG_EPISODES)
        job_id = _evaluating_train_job(client, task_id)
        time.sleep(1.0)  # well inside the evaluation at step 0
        cancelled_at = time.monotonic()
        assert client.post(f"/jobs/{job_id}/cancel").status_code == 202
        # The only worker runs a probe next: it must have let go of the train job.
        probe = client.post("/tasks", json={"name": "cp", "env_id": "CartPole-v1"}).json()
        ready = wait_for(
            lambda: client.get(f"/tasks/{probe['id']}").json()["status"] == "ready", 12
        )
        assert ready, system.logs()
        assert time.monotonic() - cancelled_at < 14
        job = client.get(f"/jobs/{job_id}").json()
        assert job["status"] == "cancelled" and job["result"] is None
    assert f"job {job_id} (train): cancelled" in system.logs()


def _start_serve(data_dir: Path, port: int, log: Path) -> subprocess.Popen[bytes]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    with log.open("wb") as out:  # a file, not a pipe: nobody reads while the test waits
        return subprocess.Popen(
            [*SIMKNOT, "serve", "--data-dir", str(data_dir), "--port", str(port)],
            env={**env, **FAST},
            stdout=out,
            stderr=subprocess.STDOUT,
        )


def _worker_pid(log: Path) -> int:
    """The worker pid that ``serve`` prints once it started it."""
    line = wait_for(
        lambda: next((ln for ln in log.read_text().splitlines() if "worker pid " in ln), None),
        60,
    )
    assert line, log.read_text()
    return int(line.split("worker pid ")[1].split(",")[0])


def _gone(group: int) -> bool:
    """Whether no live process of the group ``group`` (the worker and its pool) is left.

    Zombies count as gone: killed pool processes wait there for init to reap them.
    """
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError):
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[2]) == group and fields[0] != "Z":  # state, ppid, pgrp
                return False
    return True


def _kill_leftovers(pid: int) -> None:
    for kill in (lambda: os.killpg(pid, signal.SIGKILL), lambda: os.kill(pid, signal.SIGKILL)):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            kill()


def test_sigterm_to_serve_stops_its_busy_worker_within_seconds(tmp_path: Path) -> None:
    data_dir, port, log = tmp_path / "data", free_port(), tmp_path / "serve.log"
    process = _start_serve(data_dir, port, log)
    worker_pid = _worker_pid(log)
    try:
        url = f"http://127.0.0.1:{port}"
        assert wait_for(lambda: _live(url), 60), "serve did not become ready"
        token = (data_dir / "api-token").read_text().strip()
        headers = {"Authorization": f"Bearer {token}"}
        with httpx.Client(base_url=f"{url}/api/v1", headers=headers, timeout=30) as client:
            job_id = _evaluating_train_job(client, ready_task(client, LONG_EPISODES))
        time.sleep(1.0)
        stopped_at = time.monotonic()
        process.send_signal(signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=15)
        assert wait_for(lambda: _gone(worker_pid), 10), log.read_text()[-4000:]
        took = time.monotonic() - stopped_at
    finally:
        if process.poll() is None:
            process.kill()
        _kill_leftovers(worker_pid)
    assert process.returncode == 0, log.read_text()[-4000:]
    assert took < 8, (took, log.read_text()[-4000:])
    # Left as a dead worker leaves it: running, for the reaper to re-queue on the next start.
    with contextlib.closing(sqlite3.connect(data_dir / "simknot.sqlite")) as database:
        status, attempts = database.execute(
            "select status, attempts from jobs where id = ?", (job_id,)
        ).fetchone()
    assert (status, attempts) == ("running", 1)


def _live(url: str) -> bool:
    try:
        return httpx.get(f"{url}/readyz", timeout=2).status_code == 200
    except httpx.HTTPError:
        return False
