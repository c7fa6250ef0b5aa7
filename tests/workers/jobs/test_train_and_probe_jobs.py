"""The ``probe`` and ``train`` handlers against a fake client: their inputs and requests."""

from pathlib import Path

import pydantic
import pytest

from tests.workers.jobs.fake_client import fake_run
from workers.jobs.entries import local_entries
from workers.jobs.probe import probe_job
from workers.jobs.train import train_job

TASK = {"id": 1, "name": "ip", "env_id": "InvertedPendulum-v5", "reward": "dense"}


def test_probe_reports_the_spaces_and_sends_nothing(tmp_path: Path) -> None:
    run, client = fake_run({"kind": "probe", "task": TASK}, tmp_path)
    spaces = probe_job(run)
    assert spaces["observation_space"]["shape"] == [4]
    assert spaces["action_space"]["shape"] == [1] and spaces["max_episode_steps"] == 1000
    assert run.phase == "probing" and client.calls == []


def test_train_records_one_run_per_seed_with_its_curve(tmp_path: Path) -> None:
    spec = {"kind": "train", "task": TASK, "seeds": [3, 4], "budget": "smoke", "steps": 200}
    run, client = fake_run(spec, tmp_path)
    result = train_job(run)
    runs = client.named("run")
    assert [(r["job_id"], r["name"], r["seed"]) for r in runs] == [(7, "train", 3), (7, "train", 4)]
    assert all(r["config"]["seed"] == r["seed"] and "budget" in r["config"] for r in runs)
    assert result["steps"] == 200 and result["run_ids"] == [1, 2]
    assert len(result["final_mean_returns"]) == 2 and "entry_id" not in result
    posted = client.series()
    for run_id, final in zip((1, 2), result["final_mean_returns"], strict=True):
        assert posted[(run_id, "episode_return")][-1][1] == pytest.approx(final)  # the curve
        episodes = posted[(run_id, "train_episode_return")]  # and every training episode
        assert episodes and all(0 < step <= 200 for step, _ in episodes)


def test_a_spec_of_another_kind_fails_before_any_request(tmp_path: Path) -> None:
    run, client = fake_run({"kind": "train", "task": TASK, "seeds": "three"}, tmp_path)
    with pytest.raises(pydantic.ValidationError):
        train_job(run)
    assert client.calls == []


def test_train_into_a_knowledge_base_uploads_the_entry_once_and_other_jobs_load_it(
    tmp_path: Path,
) -> None:
    spec = {"kind": "train", "task": TASK, "seeds": [3], "budget": "smoke", "steps": 300,
            "knowledge_base_id": 2}  # fmt: skip
    run, client = fake_run(spec, tmp_path / "first")
    result = train_job(run)
    (entry,) = client.knowledge[2]
    assert result["entry_id"] == entry["id"] and entry["task_id"] == 1
    assert entry["n_transitions"] == 300 and entry["metadata"]["key"] == "job-7:entry"
    uploaded = {u["kind"]: u for u in client.named("upload")}
    assert set(uploaded) == {"dataset", "policy", "entry"}
    assert uploaded["policy"]["metadata"]["hidden_sizes"]  # policy.json rides along
    assert entry["policy_artifact_id"] != entry["dataset_artifact_id"]
    again, _ = fake_run(spec, tmp_path / "again")  # a redelivery: nothing is trained again
    again.client = client
    assert train_job(again) == {"entry_id": entry["id"], "redelivered": True}
    assert len(client.knowledge[2]) == 1
    reader, _ = fake_run({"kind": "align"}, tmp_path / "reader", job_id=8)
    reader.client = client
    (loaded,) = local_entries(reader, 2).values()
    assert loaded.meta["task"]["env_id"] == "InvertedPendulum-v5"
    assert loaded.meta["n_transitions"] == 300 and loaded.dataset().obs.shape == (300, 4)
    assert local_entries(reader, 2, kind="discrete") == {}
