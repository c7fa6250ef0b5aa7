"""``transfer`` with ``method: apgt`` and on a discrete target, against a fake client.

Each test fills a knowledge base with a real ``train`` job first (a SAC entry with its critic;
a Q-learning entry), then runs the transfer on it and checks what it sent and returned.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.workers.jobs.fake_client import FakeClient, fake_run
from workers.jobs.train import train_job
from workers.jobs.transfer import transfer_job

IP = {"id": 1, "name": "ip", "env_id": "InvertedPendulum-v5", "reward": "dense"}
FROZEN = {"id": 2, "name": "fl", "env_id": "FrozenLake-v1"}
KB = 3


def trained_entry(task: dict, tmp_path: Path, **extra: object) -> tuple[FakeClient, int]:
    spec = {"kind": "train", "task": task, "seeds": [5], "budget": "smoke",
            "knowledge_base_id": KB, **extra}  # fmt: skip
    run, client = fake_run(spec, tmp_path / "train", job_id=1)
    return client, train_job(run)["entry_id"]


def test_apgt_records_its_sources_selections_and_curves(tmp_path: Path) -> None:
    client, entry_id = trained_entry(IP, tmp_path, steps=300)
    spec = {"kind": "transfer", "task": IP, "knowledge_base_id": KB, "seeds": [0, 1],
            "budget": "smoke", "method": "apgt"}  # fmt: skip
    run, _ = fake_run(spec, tmp_path / "apgt", job_id=9)
    run.client = client  # type: ignore[assignment]
    client.calls.clear()
    result = transfer_job(run)
    assert result["method"] == "apgt" and result["sources"] == [entry_id]
    assert result["skipped"] == {}
    assert result["selections"] and all(
        s["chosen"] == entry_id and set(s["distances"]) == {str(entry_id)}
        for s in result["selections"]
    )  # service ids throughout, never the local ones
    assert result["chosen_entry_id"] == entry_id
    runs = client.named("run")
    assert [(r["name"], r["seed"], r["config"]["method"]) for r in runs] == [
        ("transfer", 0, "apgt"),
        ("transfer", 1, "apgt"),
    ]
    series = client.series()
    assert all(series[(run_id, "episode_return")] for run_id in result["run_ids"])
    assert result["ppo"] and result["apgt"]


def test_a_discrete_transfer_scores_both_value_similarities_and_posts_curves(
    tmp_path: Path,
) -> None:
    client, entry_id = trained_entry(FROZEN, tmp_path)
    spec = {"kind": "transfer", "task": FROZEN, "knowledge_base_id": KB, "seeds": [0],
            "budget": "smoke", "discrete_similarity": "state"}  # fmt: skip
    run, _ = fake_run(spec, tmp_path / "values", job_id=10)
    run.client = client  # type: ignore[assignment]
    client.calls.clear()
    result = transfer_job(run)
    assert set(result["value_similarity"]) == {str(entry_id)}
    both = result["value_similarity"][str(entry_id)]
    assert result["similarity"][str(entry_id)] == both["state"]  # the chosen score
    assert 0.0 <= both["state"] <= 1.0 and 0.0 <= both["action"] <= 1.0
    assert result["chosen_entry_id"] == entry_id
    (recorded,) = client.named("run")
    assert recorded["config"]["method"] == "value-state"
    assert client.series()[(result["run_ids"][0], "episode_return")]


def test_a_discrete_transfer_without_a_knowledge_base_is_refused(tmp_path: Path) -> None:
    spec = {"kind": "transfer", "task": FROZEN, "knowledge_base_id": None, "seeds": [0],
            "budget": "smoke"}  # fmt: skip
    run, client = fake_run(spec, tmp_path, job_id=11)
    with pytest.raises(ValueError, match="needs a knowledge base"):
        transfer_job(run)
    assert client.calls == []
