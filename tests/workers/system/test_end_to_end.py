"""End to end with real processes: the API, Celery workers, the broker and the database.

Each test runs on the embedded default (SQLite database and broker) and on PostgreSQL +
Redis: a smoke sequence over HTTP, a worker SIGKILLed mid-training, and a cancel.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pytest

from simknot.local import LocalSystem, ready_task, wait_for

pytestmark = pytest.mark.slow

SMOKE_TASKS = [
    {"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"},
    {"name": "idp", "env_id": "InvertedDoublePendulum-v5"},
    {"name": "ip-dense-again", "env_id": "InvertedPendulum-v5", "reward": "dense"},
]
LONGER = {"profile": "smoke", "total_steps": 6000}  # several seconds per step on 2 cores


def _submit(client: Any, tasks: list[dict[str, Any]], budget: Any, **extra: Any) -> dict:
    body = {"name": "e2e", "tasks": tasks, "budget": budget, "seeds": [0], **extra}
    response = client.post("/sequences", json=body)
    assert response.status_code == 202, response.text
    body: dict[str, Any] = response.json()
    return body


def _finished(client: Any, sequence_id: int) -> dict[str, Any] | None:
    body: dict[str, Any] = client.get(f"/sequences/{sequence_id}").json()
    return body if body["status"] in ("succeeded", "failed", "cancelled") else None


def test_a_smoke_sequence_runs_end_to_end(system: LocalSystem) -> None:
    with system.client() as client:
        # Algorithm 1 as written (no judge), so that every later step transfers.
        created = _submit(client, SMOKE_TASKS, "smoke", seeds=[0, 1], transfer_mode="seed")
        done = wait_for(lambda: _finished(client, created["id"]), 300, every=1)
        assert done is not None, system.logs()
        assert done["status"] == "succeeded", (done, system.logs())
        entries = client.get(f"/knowledge-bases/{created['knowledge_base_id']}/entries").json()
        entry_ids = [e["id"] for e in entries["items"]]
        assert len(entry_ids) == 3
        steps = done["steps"]
        assert [s["entry_id"] for s in steps] == entry_ids
        for step in steps:  # SPEC §2's metrics against the scratch baseline, finite
            metrics = step["metrics"]
            for key in ("jumpstart", "asymptotic_return", "total_reward", "scratch_total_reward"):
                assert math.isfinite(metrics[key]), (key, metrics)
            assert step["total_reward_ratio"] == metrics["total_reward_ratio"]
            assert isinstance(metrics["significant_periods"], list)
            # forgetting: every entry so far re-evaluated on its own task
            assert [f["entry_id"] for f in metrics["forgetting"]] == entry_ids[
                : step["position"] + 1
            ]
            assert all(math.isfinite(f["current_return"]) for f in metrics["forgetting"])
        assert done["budget"] == {"profile": "smoke", "transfer_mode": "seed"}
        for position, step in enumerate(steps):
            earlier = {str(e) for e in entry_ids[:position]}
            assert set(step["similarity"]) == earlier
            assert step["metrics"]["transfer_mode"] == "seed" and step["metrics"]["judge"] is None
            assert (step["source_entry_id"] is None) == (position == 0)
            if position:
                assert str(step["source_entry_id"]) in earlier
            # Every score has its references, margin and both spaces' diagnostics beside it.
            assert set(step["similarity_details"]) == earlier
            for details in step["similarity_details"].values():
                assert details["seeds"] == 2
                assert set(details["reference_scores"]) >= {"collapse", "uniform"}
                assert set(details["diagnostics"]) == {"states", "actions"}
        # What the transferred policy did in the transfer period, beside trivial policies.
        assert steps[0]["metrics"]["skill_check"] is None  # nothing to transfer from
        for step in steps[1:]:
            check = step["metrics"]["skill_check"]
            period = next(p for p in step["metrics"]["phases"] if p["name"] == "transfer")
            assert check["period"] == [period["start_step"], period["end_step"]]
            assert len(check["returns"]) == len(check["beats_trivial"]) == 2  # one per seed
            assert [len(r["returns"]) for r in check["references"].values()] == [10, 10]
            assert check["seeds_measured"] == sum(b is not None for b in check["beats_trivial"])
            assert (check["warning"] is None) == (
                check["seeds_measured"] == 0 or check["seeds_beating_trivial"] > 0
            )
        record = entries["items"][1]["metadata"]  # step 1 transferred from entry 0
        assert record["transferred_from"] == entry_ids[0]
        assert set(record["alignment"]["diagnostics"]) == {"states", "actions"}
        runs = client.get("/runs", params={"sequence_id": created["id"]}).json()["items"]
        assert {r["name"] for r in runs} >= {"step-0:transfer", "step-1:baseline"}
        # Step 0 learned from scratch (an empty knowledge base): its transfer run is the
        # baseline; step 2 repeats step 0's task and seeds, so it reuses that baseline.
        sources = [s["metrics"]["baseline"]["source"] for s in steps]
        assert sources == ["transfer-run", "trained", "reused"]
        assert "step-2:baseline" not in {r["name"] for r in runs}
        transfer_0 = steps[0]["metrics"]["transfer_run_ids"]
        assert steps[0]["metrics"]["baseline_run_ids"] == transfer_0
        assert steps[2]["metrics"]["baseline_run_ids"] == transfer_0
        curve = client.get(f"/runs/{runs[0]['id']}/metrics", params={"key": "episode_return"})
        assert curve.status_code == 200 and len(curve.json()["points"]) >= 2
        matrix = client.get(f"/similarity-matrices/{done['similarity_matrix_id']}").json()
        assert len(matrix["rows"]) == 3 and len(matrix["columns"]) == 2
        assert matrix["details"][1][0] == steps[1]["similarity_details"][str(entry_ids[0])]
        collapsed = sum(d["collapsed"] for row in matrix["details"] for d in row if d)
        assert len(matrix["warnings"]) == collapsed
        figures = client.get(f"/sequences/{created['id']}/figures").json()
        assert set(figures) == {"similarity", "ratios", "curves-0", "curves-1", "curves-2"}
        assert figures["similarity"]["metadata"]["after_step"] == 2  # the newest version
        png = client.get(f"/sequences/{created['id']}/figures/curves-1.png")
        assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
        assert client.get(f"/sequences/{created['id']}/figures/nope").status_code == 404


def test_a_killed_worker_is_replaced_without_duplicate_entries(system: LocalSystem) -> None:
    with system.client() as client:
        created = _submit(client, SMOKE_TASKS[:2], LONGER, baseline=False)

        def training() -> bool:
            job = client.get(f"/jobs/{created['job_id']}").json()
            return job["status"] == "running" and job["phase"] in ("training", "transfer")

        assert wait_for(training, 120), system.logs()
        system.kill(system.workers[0])
        system.start_worker()
        done = wait_for(lambda: _finished(client, created["id"]), 300, every=1)
        assert done is not None and done["status"] == "succeeded", (done, system.logs())
        entries = client.get(f"/knowledge-bases/{created['knowledge_base_id']}/entries").json()
        assert len(entries["items"]) == 2
        job = client.get(f"/jobs/{created['job_id']}").json()
        assert job["attempts"] >= 2


def test_cancelling_a_running_sequence_stops_it_within_ten_seconds(system: LocalSystem) -> None:
    with system.client() as client:
        created = _submit(client, SMOKE_TASKS, LONGER)

        def busy() -> bool:
            job = client.get(f"/jobs/{created['job_id']}").json()
            return job["status"] == "running" and job["progress"] > 0

        assert wait_for(busy, 120), system.logs()
        cancelled_at = time.monotonic()
        assert client.post(f"/sequences/{created['id']}/cancel").status_code == 202
        sequence = client.get(f"/sequences/{created['id']}").json()
        assert sequence["status"] == "cancelled"
        # The worker stops the work: it is free to run a new job within 10 s.
        probe = client.post("/tasks", json={"name": "cp", "env_id": "CartPole-v1"}).json()
        ready = wait_for(
            lambda: client.get(f"/tasks/{probe['id']}").json()["status"] == "ready", 10
        )
        assert ready, system.logs()
        assert time.monotonic() - cancelled_at < 12
        job = client.get(f"/jobs/{created['job_id']}").json()
        assert job["status"] == "cancelled"


def test_alignments_fan_out_to_other_workers(system: LocalSystem) -> None:
    # Two fresh workers whose parent waits long enough for the other to poll, even on a
    # loaded machine (the default 2 s grace is a lone worker's cost per step).
    system.kill(system.workers[0])
    system.env["SIMKNOT_FAN_OUT_GRACE_SECONDS"] = "30"
    helpers = [system.start_worker(), system.start_worker()]
    for worker in helpers:  # a worker still starting cannot take a child (the parent would)
        system.wait_until_consuming(worker)
    with system.client() as client:
        created = _submit(client, SMOKE_TASKS, "smoke", baseline=False)
        done = wait_for(lambda: _finished(client, created["id"]), 300, every=1)
        assert done is not None and done["status"] == "succeeded", (done, system.logs())
        jobs = client.get("/jobs", params={"sequence_id": created["id"], "limit": 500}).json()
        parent = next(j for j in jobs["items"] if j["kind"] == "sequence")
        aligns = [j for j in jobs["items"] if j["kind"] == "align"]
        assert len(aligns) == 1 + 2  # step 1 against 1 entry, step 2 against 2
        assert all(j["parent_id"] == parent["id"] and j["status"] == "succeeded" for j in aligns)
        helped = {j["worker"] for j in aligns} - {parent["worker"]}
        assert helped, ("no other worker helped", [j["worker"] for j in aligns], system.logs())


def test_a_failing_step_fails_the_sequence_and_keeps_what_was_stored(system: LocalSystem) -> None:
    with system.client() as client:
        # valid to the service (a string map name), but FrozenLake has no map "nope"
        broken = {"name": "broken", "env_id": "FrozenLake-v1", "env_kwargs": {"map_name": "nope"}}
        created = _submit(client, [SMOKE_TASKS[0], broken], "smoke", baseline=False)
        done = wait_for(lambda: _finished(client, created["id"]), 300, every=1)
        assert done is not None and done["status"] == "failed", (done, system.logs())
        assert "nope" in done["error"] and done["error"].startswith("sampling: ")
        assert [s["status"] for s in done["steps"]] == ["succeeded", "failed"]
        assert "nope" in done["steps"][1]["error"]
        entries = client.get(f"/knowledge-bases/{created['knowledge_base_id']}/entries").json()
        assert [e["id"] for e in entries["items"]] == [done["steps"][0]["entry_id"]]


def test_a_knowledge_base_prefilled_by_train_jobs_serves_a_sequence(system: LocalSystem) -> None:
    """Table 6.1's setting over HTTP: one ``train`` job per task fills the KB first."""
    with system.client() as client:
        kb = client.post("/knowledge-bases", json={"name": "prefilled"})
        assert kb.status_code == 201, kb.text
        kb_id = kb.json()["id"]
        task_ids = [ready_task(client, task) for task in SMOKE_TASKS[:2]]
        jobs = []
        for task_id in task_ids:
            body = {"kind": "train", "task_id": task_id, "knowledge_base_id": kb_id}
            response = client.post("/jobs", json={**body, "budget": "smoke", "seeds": [0]})
            assert response.status_code == 202, response.text
            jobs.append(response.json()["id"])
        for job_id in jobs:
            job = wait_for(
                lambda j=job_id: (
                    (b := client.get(f"/jobs/{j}").json())["status"]
                    in ("succeeded", "failed", "cancelled")
                    and b
                ),
                300,
                every=1,
            )
            assert job and job["status"] == "succeeded", (job, system.logs())
        entries = client.get(f"/knowledge-bases/{kb_id}/entries").json()["items"]
        assert sorted(e["task_id"] for e in entries) == sorted(task_ids)
        assert all(e["n_transitions"] > 0 and math.isfinite(e["final_return"]) for e in entries)
        prefilled = {str(e["id"]) for e in entries}

        created = _submit(
            client, [SMOKE_TASKS[2]], "smoke", knowledge_base_id=kb_id, baseline=False
        )
        assert created["knowledge_base_id"] == kb_id
        done = wait_for(lambda: _finished(client, created["id"]), 300, every=1)
        assert done is not None and done["status"] == "succeeded", (done, system.logs())
        (step,) = done["steps"]
        assert set(step["similarity"]) == prefilled  # scored against every pre-filled entry
        assert str(step["source_entry_id"]) in prefilled
        after = client.get(f"/knowledge-bases/{kb_id}/entries").json()["items"]
        assert len(after) == 3 and step["entry_id"] in {e["id"] for e in after}


DISCRETE_TASKS = [
    {"name": "fl", "env_id": "FrozenLake-v1", "env_kwargs": {"is_slippery": False}},
    {"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"},
    {"name": "mc", "env_id": "MountainCar-v0", "discretize": "seed"},
    {"name": "fl-again", "env_id": "FrozenLake-v1", "env_kwargs": {"is_slippery": False}},
]


def test_a_discrete_sequence_compares_targets_with_entries_of_their_own_kind(
    system: LocalSystem,
) -> None:
    """Chapter 4 over HTTP: Q-learning steps next to a SAC step in one knowledge base."""
    with system.client() as client:
        created = _submit(client, DISCRETE_TASKS, "smoke", seeds=[0, 1])
        done = wait_for(lambda: _finished(client, created["id"]), 300, every=1)
        assert done is not None and done["status"] == "succeeded", (done, system.logs())
        entries = client.get(f"/knowledge-bases/{created['knowledge_base_id']}/entries").json()
        kinds = [e["kind"] for e in entries["items"]]
        assert kinds == ["discrete", "continuous", "discrete", "discrete"]
        fl, _, mc, _ = (e["id"] for e in entries["items"])
        steps = done["steps"]
        assert [set(s["similarity"]) for s in steps] == [
            set(),
            set(),  # the continuous target has no continuous entry to compare with
            {str(fl)},
            {str(fl), str(mc)},
        ]
        assert steps[0]["source_entry_id"] is None and steps[1]["source_entry_id"] is None
        assert steps[2]["source_entry_id"] == fl
        assert steps[3]["source_entry_id"] in (fl, mc)
        for step in steps:
            metrics = step["metrics"]
            assert math.isfinite(metrics["total_reward"]), metrics
            assert math.isfinite(metrics["scratch_total_reward"]), metrics
            assert [f["entry_id"] for f in metrics["forgetting"]] == [
                e["id"] for e in entries["items"][: step["position"] + 1]
            ]
        assert set(steps[3]["metrics"]["value_similarity"]) == {str(fl), str(mc)}
        assert steps[3]["metrics"]["similarity_score"] == "state"
        for score in steps[3]["metrics"]["value_similarity"].values():
            assert 0.0 <= score["state"] <= 1.0 and 0.0 <= score["action"] <= 1.0
        runs = client.get("/runs", params={"sequence_id": created["id"]}).json()["items"]
        transfer = next(r for r in runs if r["name"] == "step-3:transfer")
        curve = client.get(f"/runs/{transfer['id']}/metrics", params={"key": "episode_return"})
        points = curve.json()["points"]
        assert [p["step"] for p in points][:3] == [0, 50, 100]  # evaluations every 50 episodes
        assert points[-1]["step"] == 400
        matrix = client.get(f"/similarity-matrices/{done['similarity_matrix_id']}").json()
        assert len(matrix["rows"]) == 4
        png = client.get(f"/sequences/{created['id']}/figures/curves-3.png")
        assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
