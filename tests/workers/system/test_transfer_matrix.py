"""``transfer-matrix`` jobs over HTTP with real processes, on SQLite and PostgreSQL + Redis.

A knowledge base pre-filled by two ``train`` jobs; a matrix job for one target against both
entries (three child ``transfer`` jobs: two forced sources and scratch). A worker SIGKILLed
mid-matrix is replaced and the matrix still finishes with each child run once; a cancel
stops the parent and its children.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pytest

from simknot.local import LocalSystem, ready_task, wait_for

pytestmark = pytest.mark.slow

TASKS = [
    {"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"},
    {"name": "idp", "env_id": "InvertedDoublePendulum-v5"},
]
TERMINAL = ("succeeded", "failed", "cancelled")


def _finished_job(client: Any, job_id: int, seconds: float = 300) -> dict[str, Any]:
    job = wait_for(
        lambda: (b := client.get(f"/jobs/{job_id}").json())["status"] in TERMINAL and b,
        seconds,
        every=1,
    )
    assert job, f"job {job_id} did not finish in {seconds} s"
    return job  # type: ignore[no-any-return]


def _prefilled(client: Any, system: LocalSystem) -> tuple[int, list[int]]:
    kb_id = client.post("/knowledge-bases", json={"name": "matrix"}).json()["id"]
    task_ids = [ready_task(client, task) for task in TASKS]
    for task_id in task_ids:
        body = {"kind": "train", "task_id": task_id, "knowledge_base_id": kb_id}
        job = client.post("/jobs", json={**body, "budget": "smoke", "seeds": [0]}).json()
        assert _finished_job(client, job["id"])["status"] == "succeeded", system.logs()
    return kb_id, task_ids


def _children(client: Any, parent_id: int) -> list[dict[str, Any]]:
    params = {"parent_id": parent_id, "limit": 500}
    items: list[dict[str, Any]] = client.get("/jobs", params=params).json()["items"]
    return items


def _submit(client: Any, kb_id: int, task_id: int, budget: Any) -> int:
    body = {
        "kind": "transfer-matrix",
        "task_ids": [task_id],
        "knowledge_base_id": kb_id,
        "budget": budget,
        "seeds": [0, 1],
    }
    response = client.post("/jobs", json=body)
    assert response.status_code == 202, response.text
    job_id: int = response.json()["id"]
    return job_id


def test_a_matrix_survives_a_killed_worker(system: LocalSystem) -> None:
    with system.client() as client:
        kb_id, task_ids = _prefilled(client, system)
        job_id = _submit(client, kb_id, task_ids[0], {"profile": "smoke", "total_steps": 2000})
        # Kill the worker once the first child finished and the parent is mid-matrix.
        assert wait_for(
            lambda: any(j["status"] == "succeeded" for j in _children(client, job_id)), 240
        ), system.logs()
        system.kill(system.workers[0])
        system.start_worker()
        job = _finished_job(client, job_id)
        assert job["status"] == "succeeded", (job, system.logs())
        assert job["attempts"] >= 2
        children = _children(client, job_id)
        assert len(children) == 3  # keyed: the redelivered parent found the same children
        assert all(c["status"] == "succeeded" for c in children)
        matrix = job["result"]
        (row,) = matrix["rows"]
        assert row["target"] == "ip-dense"
        assert set(matrix["entry_ids"]) == {"ip-dense", "idp"}  # the entries' task names
        assert sorted(matrix["entry_ids"].values()) == sorted(
            e["id"] for e in client.get(f"/knowledge-bases/{kb_id}/entries").json()["items"]
        )
        assert set(row["cells"]) == set(matrix["entry_ids"])
        for cell in row["cells"].values():
            assert 0.0 < cell["similarity"] <= 1.0 and len(cell["realised_per_seed"]) == 2
            assert all(g is None or math.isfinite(g) for g in cell["realised_per_seed"])
            # each forced source's transferred policy, checked against trivial policies
            assert all(math.isfinite(v) for v in cell["reference_returns"].values())
            assert cell["seeds_beating_trivial"] in (0, 1, 2)
        assert row["chosen"] in row["cells"] and sorted(matrix["child_job_ids"]) == sorted(
            c["id"] for c in children
        )
        figure = client.get(f"/artifacts/{matrix['figure_artifact_id']}/content")
        assert figure.status_code == 200 and figure.content[:4] == b"\x89PNG"


def test_cancelling_a_matrix_stops_it_and_its_children(system: LocalSystem) -> None:
    with system.client() as client:
        kb_id, task_ids = _prefilled(client, system)
        job_id = _submit(client, kb_id, task_ids[0], {"profile": "smoke", "total_steps": 20000})
        assert wait_for(
            lambda: any(j["status"] == "running" for j in _children(client, job_id)), 120
        ), system.logs()
        cancelled_at = time.monotonic()
        assert client.post(f"/jobs/{job_id}/cancel").status_code in (200, 202)
        # The worker drops the matrix: it is free to probe a new task within ~10 s.
        probe = client.post("/tasks", json={"name": "cp", "env_id": "CartPole-v1"}).json()
        assert wait_for(
            lambda: client.get(f"/tasks/{probe['id']}").json()["status"] == "ready", 12
        ), system.logs()
        assert time.monotonic() - cancelled_at < 14
        assert client.get(f"/jobs/{job_id}").json()["status"] == "cancelled"
        assert all(c["status"] == "cancelled" for c in _children(client, job_id))
