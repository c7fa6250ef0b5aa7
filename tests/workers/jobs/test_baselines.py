"""The sequence job's baseline store over the service: what it asks, what it keeps."""

from pathlib import Path

import numpy as np

from tests.workers.jobs.fake_client import fake_run
from workers.core.lifelong.baseline import StoredBaseline
from workers.jobs.baselines import ServiceBaselines


def test_a_kept_baseline_names_its_job_sequence_and_runs_and_is_found_again(
    tmp_path: Path,
) -> None:
    run, client = fake_run({"kind": "sequence"}, tmp_path, job_id=9)
    store = ServiceBaselines(run, 4, lambda position, role: [10 + position, 20])
    key = "ab" * 32
    assert store.find(key) is None
    curves = np.array([[1.0, 2.0, 3.5], [0.5, 1.5, 2.5]])
    origin = {"position": 2, "role": "scratch"}
    store.keep(StoredBaseline(key, {"env_id": "Hopper-v5"}, [0, 10, 20], curves, origin))
    (kept,) = client.named("keep_baseline")
    assert kept["key"] == key
    assert kept["body"].origin == {**origin, "job_id": 9, "sequence_id": 4, "run_ids": [12, 20]}
    found = store.find(key)
    assert found is not None and found.steps == [0, 10, 20]
    assert np.array_equal(found.curves, curves) and found.origin["run_ids"] == [12, 20]


def test_a_baseline_of_no_step_keeps_no_runs(tmp_path: Path) -> None:
    run, client = fake_run({"kind": "sequence"}, tmp_path)
    store = ServiceBaselines(run, 1, lambda position, role: [99])
    store.keep(StoredBaseline("cd" * 32, {}, [0], np.zeros((1, 1)), {"note": "offline"}))
    assert client.named("keep_baseline")[0]["body"].origin["run_ids"] == []
