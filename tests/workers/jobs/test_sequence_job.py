"""The ``sequence`` job in this process against a real service: the HTTP ports end to end.

No Celery: the test claims the jobs itself with ``run_job``, as a worker would, so the ports
(entries fetched and consolidated over HTTP, step PATCHes, curves, figures, fanned-out
alignments run inline) are exercised without spawning processes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest
import torch

from tests.workers.live_service import LiveService
from workers.celery_app import handlers
from workers.client import ServiceClient
from workers.jobs.runner import run_job
from workers.settings import WorkerSettings

IP = {"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"}


def _as_user(service: LiveService) -> httpx.Client:
    headers = {"Authorization": f"Bearer {service.user_token}"}
    return httpx.Client(base_url=f"{service.url}/api/v1", headers=headers, timeout=30)


def _run_queued(user: httpx.Client, settings: WorkerSettings, kind: str) -> list[str]:
    """Claim and run every queued job of ``kind``, as a worker would; their outcomes."""
    jobs = user.get("/jobs", params={"kind": kind, "status": "queued"}).json()["items"]
    return [run_job(job["id"], handlers()[kind], settings) for job in jobs]


def test_a_sequence_job_runs_its_steps_over_http(
    service: LiveService, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    torch.set_num_threads(1)
    listings: list[int] = []
    list_entries = ServiceClient.entries

    def counted(client: ServiceClient, knowledge_base_id: int) -> list[dict[str, Any]]:
        listings.append(knowledge_base_id)
        return list_entries(client, knowledge_base_id)

    monkeypatch.setattr(ServiceClient, "entries", counted)
    settings = WorkerSettings(
        data_dir=tmp_path / "worker", api_url=service.url, worker_token=service.worker_token,
        fan_out_grace_seconds=0.0,  # nobody else takes the alignments: run them at once
    )  # fmt: skip
    with _as_user(service) as user:
        body = {"name": "two", "tasks": [IP, {**IP, "name": "ip-again"}], "budget": "smoke"}
        created = user.post("/sequences", json=body)
        assert created.status_code == 202, created.text
        assert _run_queued(user, settings, "probe") == ["succeeded", "succeeded"]
        assert _run_queued(user, settings, "sequence") == ["succeeded"]
        sequence: dict[str, Any] = user.get(f"/sequences/{created.json()['id']}").json()
        entries = user.get(f"/knowledge-bases/{sequence['knowledge_base_id']}/entries").json()
        aligns = user.get("/jobs", params={"kind": "align"}).json()["items"]
        artifacts = user.get("/artifacts", params={"job_id": sequence["job_id"]}).json()["items"]
    first, second = sequence["steps"]
    assert sequence["status"] == "succeeded"
    assert [s["status"] for s in sequence["steps"]] == ["succeeded", "succeeded"]
    assert [e["id"] for e in entries["items"]] == [first["entry_id"], second["entry_id"]]
    assert first["similarity"] == {} and first["source_entry_id"] is None
    assert set(second["similarity"]) == {str(first["entry_id"])}
    assert second["source_entry_id"] == first["entry_id"]
    assert "collapse" in second["similarity_details"][str(first["entry_id"])]["reference_scores"]
    assert [a["status"] for a in aligns] == ["succeeded"]  # step 1's one entry, fanned out
    assert len(listings) == 2 + 1  # once per step, and once by the align job
    metrics = second["metrics"]
    assert metrics["transfer_run_ids"] and metrics["baseline_run_ids"]
    # The default transfer mode judged the one entry's candidates and warm-started from it.
    assert metrics["transfer_mode"] == "warm-start"
    for verdict, plan in zip(metrics["judge"], metrics["plans"], strict=True):
        assert {str(c["entry_id"]) for c in verdict["candidates"]} == {str(first["entry_id"])}
        assert not verdict["refused"] and str(plan["entry_id"]) == str(first["entry_id"])
    assert all(w is not None for w in metrics["warm_start"])
    assert [f["entry_id"] for f in metrics["forgetting"]] == [first["entry_id"], second["entry_id"]]
    lineage = entries["items"][1]["metadata"]
    assert lineage["transferred_from"] == first["entry_id"] and lineage["name"] == "ip-again"
    figures = sorted(a["metadata"]["figure"] for a in artifacts if a["kind"] == "figure")
    assert figures == ["curves-0", "curves-1", "ratios", "ratios", "similarity", "similarity"]


def test_a_discrete_train_then_transfer_job_over_http(service: LiveService, tmp_path: Path) -> None:
    settings = WorkerSettings(
        data_dir=tmp_path / "worker", api_url=service.url, worker_token=service.worker_token
    )
    lake = {"name": "lake", "env_id": "FrozenLake-v1", "env_kwargs": {"is_slippery": False}}
    with _as_user(service) as user:
        task = user.post("/tasks", json=lake).json()
        kb = user.post("/knowledge-bases", json={"name": "lakes"}).json()
        assert _run_queued(user, settings, "probe") == ["succeeded"]
        trained = {"kind": "train", "task_id": task["id"], "knowledge_base_id": kb["id"],
                   "budget": "smoke", "seeds": [0]}  # fmt: skip
        assert user.post("/jobs", json=trained).status_code == 202
        assert _run_queued(user, settings, "train") == ["succeeded"]
        transfer = {"kind": "transfer", "task_id": task["id"], "knowledge_base_id": kb["id"],
                    "budget": "smoke", "seeds": [0, 1]}  # fmt: skip
        job = user.post("/jobs", json=transfer).json()
        assert _run_queued(user, settings, "transfer") == ["succeeded"]
        result = user.get(f"/jobs/{job['id']}").json()["result"]
        entries = user.get(f"/knowledge-bases/{kb['id']}/entries").json()["items"]
    assert [e["kind"] for e in entries] == ["discrete"]
    entry_id = entries[0]["id"]
    assert set(result["similarity"]) == set(result["value_similarity"]) == {str(entry_id)}
    assert result["chosen_entry_id"] == entry_id and len(result["run_ids"]) == 2


def test_a_second_sequence_reuses_the_baselines_of_the_first(
    service: LiveService, tmp_path: Path
) -> None:
    """Same tasks, seeds and budget: the second sequence trains no baseline and points at the
    first one's runs; the first trains its step-1 baseline beside the transfer run (a task
    repeated within one sequence would already reuse its first step's)."""
    torch.set_num_threads(1)
    settings = WorkerSettings(
        data_dir=tmp_path / "worker", api_url=service.url, worker_token=service.worker_token,
        fan_out_grace_seconds=0.0,
    )  # fmt: skip
    idp = {"name": "idp", "env_id": "InvertedDoublePendulum-v5"}
    body = {"tasks": [IP, idp, {**IP, "name": "ip-again"}], "budget": "smoke", "seeds": [7],
            "concurrent_baseline": True}  # fmt: skip
    with _as_user(service) as user:
        steps = []
        for name in ("trains", "reuses"):
            created = user.post("/sequences", json={**body, "name": name})
            assert created.status_code == 202, created.text
            _run_queued(user, settings, "probe")
            assert _run_queued(user, settings, "sequence") == ["succeeded"]
            sequence = user.get(f"/sequences/{created.json()['id']}").json()
            assert sequence["options"]["concurrent_baseline"] is True
            steps.append([s["metrics"] for s in sequence["steps"]])
        stored = user.get("/baselines").json()["items"]
        points = user.get(f"/runs/{steps[0][1]['baseline_run_ids'][0]}/metrics")
    trained, reused = steps
    assert [m["baseline"]["source"] for m in trained] == ["transfer-run", "concurrent", "reused"]
    assert [m["baseline"]["source"] for m in reused] == ["reused"] * 3
    assert trained[0]["baseline_run_ids"] == trained[0]["transfer_run_ids"]
    assert trained[2]["baseline_run_ids"] == trained[0]["transfer_run_ids"]  # the same task
    for first, second in zip(trained, reused, strict=True):
        assert second["baseline"]["key"] == first["baseline"]["key"]
        assert second["baseline_run_ids"] == first["baseline_run_ids"]  # the curves' runs
        assert second["total_reward_ratio"] == first["total_reward_ratio"]
    mine = [b for b in stored if b["seeds"] == [7]]
    assert {b["key"] for b in mine} == {m["baseline"]["key"] for m in trained}
    assert all(b["origin"]["job_id"] and b["origin"]["run_ids"] for b in mine)
    assert points.status_code == 200 and points.json()["points"]  # recorded live, as ever


@pytest.mark.skipif(torch.cuda.is_available(), reason="this worker has the GPU asked for")
def test_a_job_asking_for_a_gpu_this_worker_lacks_fails_at_once_saying_so(
    service: LiveService, tmp_path: Path
) -> None:
    settings = WorkerSettings(
        data_dir=tmp_path / "worker", api_url=service.url, worker_token=service.worker_token
    )
    with _as_user(service) as user:
        task = user.post("/tasks", json=IP).json()
        kb = user.post("/knowledge-bases", json={"name": "empty"}).json()
        assert _run_queued(user, settings, "probe") == ["succeeded"]
        body = {"kind": "transfer", "task_id": task["id"], "knowledge_base_id": kb["id"],
                "budget": {"profile": "smoke", "device": "cuda"}, "seeds": [0]}  # fmt: skip
        job = user.post("/jobs", json=body).json()
        assert _run_queued(user, settings, "transfer") == ["failed"]
        failed = user.get(f"/jobs/{job['id']}").json()
        runs = user.get("/runs", params={"job_id": job["id"]}).json()["items"]
    assert "device 'cuda' was asked for, but this worker has no CUDA device" in failed["error"]
    assert runs == []  # it failed before sampling: nothing was trained


def test_an_apgt_transfer_job_over_http_reads_the_critic_a_train_job_stored(
    service: LiveService, tmp_path: Path
) -> None:
    torch.set_num_threads(1)
    settings = WorkerSettings(
        data_dir=tmp_path / "worker", api_url=service.url, worker_token=service.worker_token
    )
    with _as_user(service) as user:
        task = user.post("/tasks", json=IP).json()
        kb = user.post("/knowledge-bases", json={"name": "sources"}).json()
        assert _run_queued(user, settings, "probe") == ["succeeded"]
        trained = {"kind": "train", "task_id": task["id"], "knowledge_base_id": kb["id"],
                   "budget": "smoke", "seeds": [0], "steps": 400}  # fmt: skip
        assert user.post("/jobs", json=trained).status_code == 202
        assert _run_queued(user, settings, "train") == ["succeeded"]
        body = {"kind": "transfer", "task_id": task["id"], "knowledge_base_id": kb["id"],
                "method": "apgt", "budget": "smoke", "seeds": [0, 1]}  # fmt: skip
        job = user.post("/jobs", json=body)
        assert job.status_code == 202, job.text
        assert _run_queued(user, settings, "transfer") == ["succeeded"]
        result = user.get(f"/jobs/{job.json()['id']}").json()["result"]
        entry = user.get(f"/knowledge-bases/{kb['id']}/entries").json()["items"][0]
        runs = user.get("/runs", params={"job_id": job.json()["id"]}).json()["items"]
    assert result["method"] == "apgt" and result["sources"] == [entry["id"]]
    assert result["skipped"] == {} and result["chosen_entry_id"] == entry["id"]
    assert {s["seed_index"] for s in result["selections"]} == {0, 1}
    assert all(set(s["distances"]) == {str(entry["id"])} for s in result["selections"])
    assert len(result["run_ids"]) == 2 == len(runs) and result["ppo"]["n_steps"] == 2048


def test_an_apgt_sequence_over_http_stores_ppo_entries_and_transfers_from_them(
    service: LiveService, tmp_path: Path
) -> None:
    torch.set_num_threads(1)
    settings = WorkerSettings(
        data_dir=tmp_path / "worker", api_url=service.url, worker_token=service.worker_token,
        fan_out_grace_seconds=0.0,
    )  # fmt: skip
    budget = {"profile": "smoke", "total_steps": 600, "eval_every": 300}
    with _as_user(service) as user:
        body = {"name": "apgt", "tasks": [IP, {**IP, "name": "ip-again"}], "method": "apgt",
                "budget": budget, "concurrent_baseline": False}  # fmt: skip
        created = user.post("/sequences", json=body)
        assert created.status_code == 202, created.text
        assert _run_queued(user, settings, "probe") == ["succeeded", "succeeded"]
        assert _run_queued(user, settings, "sequence") == ["succeeded"]
        sequence = user.get(f"/sequences/{created.json()['id']}").json()
        entries = user.get(f"/knowledge-bases/{sequence['knowledge_base_id']}/entries").json()
    first, second = sequence["steps"]
    assert sequence["method"] == "apgt" and [s["status"] for s in sequence["steps"]] == [
        "succeeded", "succeeded"
    ]  # fmt: skip
    record = second["metrics"]["apgt"]
    assert record["sources"] == [str(first["entry_id"])]
    assert second["source_entry_id"] == first["entry_id"]
    assert [e["id"] for e in entries["items"]] == [first["entry_id"], second["entry_id"]]
    assert second["metrics"]["baseline"]["source"] == "reused"
