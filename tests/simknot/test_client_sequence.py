"""A sequence through ``simknot.Client`` on the embedded default (``simknot serve``), to the
DataFrames a notebook draws from."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

import simknot
from simknot.local import LocalSystem

SEQUENCE = {
    "name": "client-smoke",
    "budget": "smoke",
    "seeds": [0, 1],
    "knowledge_base": None,
    "tasks": [
        {"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"},
        {"name": "ip-again", "env_id": "InvertedPendulum-v5", "reward": "dense"},
    ],
}


@pytest.fixture(scope="module")
def serving(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LocalSystem]:
    data_dir = tmp_path_factory.mktemp("served") / "data"
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    with LocalSystem(data_dir, env) as system:
        system.start_serve()
        yield system


@pytest.fixture(scope="module")
def served(serving: LocalSystem) -> Iterator[simknot.Client]:
    with simknot.Client(serving.url, data_dir=serving.data_dir) as client:
        yield client


@pytest.fixture(scope="module")
def finished(served: simknot.Client) -> dict:
    submitted = served.submit_sequence(SEQUENCE)
    return served.wait(submitted["id"], progress=True, poll=0.5, timeout=600)


def test_wait_returns_the_finished_sequence(finished: dict) -> None:
    assert finished["status"] == "succeeded"
    assert [s["status"] for s in finished["steps"]] == ["succeeded", "succeeded"]


def test_the_frames_hold_the_matrix_the_steps_the_curves_and_the_entries(
    served: simknot.Client, finished: dict
) -> None:
    similarity = served.similarity_frame(finished["id"])
    matrix = served.similarity_matrix(finished["similarity_matrix_id"])
    assert similarity.shape == (len(matrix["rows"]), len(matrix["columns"]))
    assert list(similarity.index) == [r["label"] for r in matrix["rows"]]
    steps = served.steps_frame(finished["id"])
    assert list(steps["task"]) == ["ip-dense", "ip-again"]
    second = steps.iloc[1]
    assert second["source_task"] == "ip-dense"  # the only entry there was to transfer from
    assert second["total_reward_ratio"] == finished["steps"][1]["total_reward_ratio"]
    curves = served.curves_frame(finished["id"])
    assert {"task", "method", "seed", "step", "return", "phase"} <= set(curves.columns)
    assert set(curves["seed"]) == {0, 1}
    assert set(curves[curves["task"] == "ip-again"]["method"]) == {"simknot", "sac"}
    run_id = finished["steps"][1]["metrics"]["transfer_run_ids"][0]
    api_points = served.metrics(run_id)
    mine = curves[curves["run_id"] == run_id]
    assert list(mine["step"]) == [p["step"] for p in api_points]
    assert list(mine["return"]) == pytest.approx([p["value"] for p in api_points])
    assert "transfer" in set(mine["phase"])  # the transfer period is labelled
    entries = served.entries_frame(finished["knowledge_base_id"])
    assert sorted(entries["task"]) == ["ip-again", "ip-dense"]


def test_wait_raises_when_a_sequence_does_not_succeed(served: simknot.Client) -> None:
    submitted = served.submit_sequence({**SEQUENCE, "name": "cancelled"})
    served.cancel_sequence(submitted["id"])
    with pytest.raises(simknot.SequenceFailedError, match="cancelled") as failed:
        served.wait(submitted["id"], progress=False, poll=0.2, timeout=60)
    assert failed.value.sequence["id"] == submitted["id"]


def test_a_service_sequence_exports_to_mlflow_with_the_apis_curves(
    served: simknot.Client, finished: dict, tmp_path: Path
) -> None:
    from mlflow import MlflowClient

    from simknot.export import to_mlflow, to_tensorboard

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    record = served.record(finished["id"])
    parent_id = to_mlflow(record, uri, artifact_location=str(tmp_path / "artifacts"))
    client = MlflowClient(tracking_uri=uri)
    children = client.search_runs(
        [client.get_run(parent_id).info.experiment_id],
        filter_string=f"tags.`mlflow.parentRunId` = '{parent_id}'",
    )
    assert len(children) == 4
    child = next(c for c in children if c.data.params["position"] == "1"
                 and c.data.params["seed"] == "0")  # fmt: skip
    run_id = finished["steps"][1]["metrics"]["transfer_run_ids"][0]
    api_points = served.metrics(run_id)
    history = client.get_metric_history(child.info.run_id, "return")
    assert [(m.step, m.value) for m in history] == [(p["step"], p["value"]) for p in api_points]
    assert {a.path for a in client.list_artifacts(parent_id, "figures")} >= {
        "figures/similarity.png"
    }
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    root = to_tensorboard(record, tmp_path / "tb")
    events = EventAccumulator(str(root / "1-ip-again" / "simknot" / "seed-0"))
    events.Reload()
    scalars = events.Scalars("return")
    assert [e.step for e in scalars] == [p["step"] for p in api_points]
    assert [e.value for e in scalars] == pytest.approx([p["value"] for p in api_points])  # f32


def test_artifacts_stream_to_a_file_and_a_missing_one_leaves_none(
    served: simknot.Client, finished: dict, tmp_path: Path
) -> None:
    figures = [a for a in served.artifacts() if a["kind"] == "figure"]
    assert figures  # the heatmap, each step's curves, the Eq. 6.1 bars
    path = served.download(figures[0]["id"], tmp_path / "deep" / "figure.png")
    assert path.read_bytes().startswith(b"\x89PNG")
    with pytest.raises(simknot.ApiError) as missing:
        served.download(987654, tmp_path / "missing.png")
    assert missing.value.status == 404
    assert not list(tmp_path.glob("missing.png*"))  # no file, no partial one


def test_the_export_command_reads_the_sequence_from_the_service(
    serving: LocalSystem, finished: dict, tmp_path: Path
) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    done = subprocess.run(
        [sys.executable, "-m", "workers.cli.main", "export", "tensorboard", str(finished["id"]),
         "--url", serving.url, "--token", serving.token, "--logdir", str(tmp_path / "tb")],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "tb" / "client-smoke" / "1-ip-again" / "simknot" / "seed-0").is_dir()
    refused = subprocess.run(
        [sys.executable, "-m", "workers.cli.main", "export", "tensorboard", "987654",
         "--url", serving.url, "--token", serving.token, "--logdir", str(tmp_path / "no")],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    assert refused.returncode == 2 and "404" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and not (tmp_path / "no").exists()
