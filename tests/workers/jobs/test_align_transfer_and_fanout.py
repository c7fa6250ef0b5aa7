"""The ``align`` and ``transfer`` handlers and the fan-out, against a fake client.

One knowledge base is filled once per module by a real ``train`` job (InvertedPendulum, dense,
300 steps at ``smoke``); each test then runs a handler on it and checks the handler's inputs
and what it sent: runs, curves, uploads, child jobs, and the result it returns.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import pytest

from tests.workers.jobs.fake_client import FakeClient, fake_run
from workers.core.transfer.pairwise import PairAlignment
from workers.jobs.align import align_job
from workers.jobs.archives import unpack_folder
from workers.jobs.runner import JobRun
from workers.jobs.train import train_job
from workers.jobs.transfer import transfer_job
from workers.settings import WorkerSettings

TASK = {"id": 1, "name": "ip", "env_id": "InvertedPendulum-v5", "reward": "dense"}
KB = 2


@pytest.fixture(scope="module")
def filled(tmp_path_factory: pytest.TempPathFactory) -> tuple[FakeClient, int]:
    """A fake service whose knowledge base ``KB`` holds one trained entry; the entry's id."""
    spec = {"kind": "train", "task": TASK, "seeds": [3], "budget": "smoke", "steps": 300,
            "knowledge_base_id": KB}  # fmt: skip
    run, client = fake_run(spec, tmp_path_factory.mktemp("train"), job_id=1)
    entry_id: int = train_job(run)["entry_id"]
    return client, entry_id


def job_on(client: FakeClient, spec: dict[str, Any], tmp_path: Path, job_id: int) -> JobRun:
    """A claimed job of ``spec`` on ``client`` (a copy's calls start empty)."""
    run, _ = fake_run(spec, tmp_path, job_id=job_id)
    run.client = client  # type: ignore[assignment]
    client.calls.clear()
    return run


def test_align_samples_aligns_scores_and_uploads_each_seeds_alignment(
    filled: tuple[FakeClient, int], tmp_path: Path
) -> None:
    client, entry_id = filled
    spec = {"kind": "align", "task": TASK, "knowledge_base_id": KB, "entry_id": entry_id,
            "seeds": [0, 1], "budget": "smoke"}  # fmt: skip
    result = align_job(job_on(client, spec, tmp_path, job_id=20))
    assert result["entry_id"] == entry_id and [p["seed"] for p in result["pairs"]] == [0, 1]
    scores = [p["similarity"]["score"] for p in result["pairs"]]
    assert result["score"] == pytest.approx(sum(scores) / 2)
    for pair in result["pairs"]:
        references = pair["similarity"]["reference_scores"]
        assert {"collapse", "uniform"} <= set(references)  # the trivial maps, beside the score
        assert "dynamics" in references and "identity_env" in references  # smoke's candidates
    uploads = client.named("upload")
    assert [u["key"] for u in uploads] == ["job-20:alignment-0", "job-20:alignment-1"]
    assert client.named("run") == []  # an alignment records no learning curve
    # What the parent will load: the uploaded archive is the seed's alignment.
    folder = unpack_folder(
        client.download(result["pairs"][1]["alignment_artifact_id"], tmp_path / "a.tar.gz"),
        tmp_path / "alignment",
    )
    loaded = PairAlignment.load(folder)
    assert (loaded.states.x_dim, loaded.states.y_dim) == (4, 4)
    assert loaded.dynamics is not None  # the dynamics fit travels with ReBA's maps


def test_align_refuses_an_entry_the_knowledge_base_lacks_before_any_work(
    filled: tuple[FakeClient, int], tmp_path: Path
) -> None:
    client, entry_id = filled
    spec = {"kind": "align", "task": TASK, "knowledge_base_id": KB, "entry_id": entry_id + 99,
            "seeds": [0], "budget": "smoke"}  # fmt: skip
    with pytest.raises(KeyError):
        align_job(job_on(client, spec, tmp_path, job_id=21))
    assert client.named("upload") == [] and client.named("run") == []


def test_transfer_records_a_curve_per_seed_and_its_similarity_row(
    filled: tuple[FakeClient, int], tmp_path: Path
) -> None:
    client, entry_id = filled
    spec = {"kind": "transfer", "task": TASK, "knowledge_base_id": KB, "seeds": [0, 1],
            "budget": "smoke", "method": "simknot"}  # fmt: skip
    run = job_on(client, spec, tmp_path, job_id=30)
    run.settings = WorkerSettings(data_dir=tmp_path, worker_token="t", fan_out=False)
    result = transfer_job(run)
    runs = client.named("run")
    assert [(r["name"], r["seed"]) for r in runs] == [("transfer", 0), ("transfer", 1)]
    assert len(set(result["run_ids"])) == 2
    assert set(result["similarity"]) == {str(entry_id)}
    assert result["chosen_entry_id"] in (None, entry_id)
    phases = [p["name"] for p in result["phases"]]
    assert phases[0] == "sampling" and "judging" in phases  # the transfer judge acted
    series = client.series()
    for run_id in result["run_ids"]:
        assert series[(run_id, "episode_return")]  # the learning curve was posted
    assert client.named("create_child") == []  # fan-out off: aligned in this process


def test_a_forced_source_that_is_not_in_the_knowledge_base_fails_before_any_run(
    filled: tuple[FakeClient, int], tmp_path: Path
) -> None:
    client, entry_id = filled
    spec = {"kind": "transfer", "task": TASK, "knowledge_base_id": KB, "seeds": [0],
            "budget": "smoke", "source_entry_id": entry_id + 99}  # fmt: skip
    with pytest.raises(ValueError, match="not a continuous entry"):
        transfer_job(job_on(client, spec, tmp_path, job_id=31))
    assert client.named("run") == []


def test_a_fanned_out_transfer_uploads_the_targets_once_and_loads_its_childs_alignments(
    filled: tuple[FakeClient, int], tmp_path: Path
) -> None:
    client, entry_id = filled
    spec = {"kind": "transfer", "task": TASK, "knowledge_base_id": KB, "seeds": [0, 1],
            "budget": "smoke"}  # fmt: skip
    run = job_on(client, spec, tmp_path, job_id=40)
    run.settings = WorkerSettings(data_dir=tmp_path, worker_token="t", fan_out=True)
    children: list[dict[str, Any]] = []

    def other_worker(child: dict[str, Any]) -> dict[str, Any]:
        children.append(child)
        return align_job(JobRun(child, 1, client, run.settings, "other:1"))  # type: ignore[arg-type]

    client.other_worker = other_worker
    try:
        result = transfer_job(run)
    finally:
        client.other_worker = None
    (created,) = client.named("create_child")
    assert created["kind"] == "align" and created["parent_id"] == 40
    assert created["key"] == f"job-40:transfer:align-{entry_id}"
    assert created["spec"]["entry_id"] == entry_id and created["spec"]["seeds"] == [0, 1]
    targets = created["spec"]["targets"]
    target_keys = [u["key"] for u in client.named("upload") if u["kind"] == "dataset"]
    assert target_keys == ["job-40:transfer:target-0", "job-40:transfer:target-1"]
    assert set(targets) == {"0", "1"}
    assert len(children) == 1  # the other worker ran it; the parent did not align itself
    # The parent's score is the child's numbers, through the map each seed chose.
    (child,) = client.jobs.values()
    per_seed = [
        [p["similarity"]["score"], *p["similarity"]["reference_scores"].values()]
        for p in child["result"]["pairs"]
    ]
    means = {(a + b) / 2 for a, b in itertools.product(*per_seed)}
    assert any(abs(result["similarity"][str(entry_id)] - m) < 1e-12 for m in means)
