"""``simknot export``: an offline ``simknot lifelong`` folder into real MLflow stores and real
TensorBoard event files, read back with their own readers."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import simknot
from simknot.export import COMPLETE_TAG, to_mlflow, to_tensorboard

ROOT = Path(__file__).resolve().parents[2]
SEQUENCE = """\
name: export-smoke
budget: smoke
seeds: [0, 1]
tasks:
  - {name: ip-dense, env_id: InvertedPendulum-v5, reward: dense}
  - {name: ip-again, env_id: InvertedPendulum-v5, reward: dense}
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    work = tmp_path_factory.mktemp("offline")
    (work / "s.yaml").write_text(SEQUENCE)
    subprocess.run(
        [sys.executable, "-m", "workers.cli.main", "lifelong", "--sequence", str(work / "s.yaml"),
         "--out", str(work / "run")],
        check=True, capture_output=True, cwd=ROOT,
    )  # fmt: skip
    return work / "run"


def simknot_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "workers.cli.main", *args],
        capture_output=True, text=True, cwd=ROOT, check=False,
    )  # fmt: skip


def test_the_folder_reads_as_the_frames_the_service_gives(folder: Path) -> None:
    record = simknot.load_folder(folder)
    steps = record.steps_frame()
    assert list(steps["task"]) == ["ip-dense", "ip-again"]
    assert steps.iloc[1]["source_task"] == "ip-dense"
    curves = record.curves_frame()
    assert set(curves["method"]) == {"simknot", "sac"} and set(curves["seed"]) == {0, 1}
    summary = json.loads((folder / "summary.json").read_text())
    first = summary["steps"][1]["curve"]
    seed_1 = curves[(curves["task"] == "ip-again") & (curves["method"] == "simknot")
                    & (curves["seed"] == 1)]  # fmt: skip
    assert list(seed_1["step"]) == first["steps"]
    assert list(seed_1["return"]) == pytest.approx(first["mean_returns_per_seed"][1])
    assert record.similarity_frame().shape == (2, 1)


@pytest.mark.parametrize("store", ["sqlite", "file"])
def test_mlflow_holds_one_nested_run_per_step_and_seed_and_a_reexport_adds_nothing(
    folder: Path, tmp_path: Path, store: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mlflow import MlflowClient

    monkeypatch.setenv("MLFLOW_ALLOW_FILE_STORE", "true")  # MLflow 3 keeps it, deprecated
    uri = f"sqlite:///{tmp_path}/mlflow.db" if store == "sqlite" else f"file:{tmp_path}/mlruns"
    record = simknot.load_folder(folder)
    parent_id = to_mlflow(record, uri, artifact_location=str(tmp_path / "artifacts"))
    client = MlflowClient(tracking_uri=uri)
    experiment = client.get_experiment_by_name("simknot/export-smoke")
    runs = client.search_runs([experiment.experiment_id])
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent_id]
    assert len(runs) == 5 and len(children) == 4  # 2 steps × 2 seeds, and the parent
    child = next(r for r in children if r.data.params["task"] == "ip-again"
                 and r.data.params["seed"] == "1")  # fmt: skip
    assert child.data.params["source_task"] == "ip-dense"
    assert json.loads(child.data.params["budget"]) == "smoke"
    history = client.get_metric_history(child.info.run_id, "return")
    curve = json.loads((folder / "summary.json").read_text())["steps"][1]["curve"]
    assert [m.step for m in history] == curve["steps"]
    assert [m.value for m in history] == pytest.approx(curve["mean_returns_per_seed"][1])
    assert child.data.metrics["total_reward_ratio"] == pytest.approx(
        record.steps[1]["total_reward_ratio"]
    )
    assert any(k.startswith("similarity.") for k in child.data.metrics)
    artifacts = {a.path for a in client.list_artifacts(parent_id)}
    assert artifacts == {"figures", "summary.json"}
    assert len(client.list_artifacts(parent_id, "figures")) == len(record.figures) > 0
    assert (
        to_mlflow(record, uri, artifact_location=str(tmp_path / "artifacts")) == parent_id
    )  # again: the same parent, nothing new
    assert len(client.search_runs([experiment.experiment_id])) == 5


def test_an_export_cut_short_is_redone(folder: Path, tmp_path: Path) -> None:
    from mlflow import MlflowClient

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    record = simknot.load_folder(folder)
    first = to_mlflow(record, uri, artifact_location=str(tmp_path / "artifacts"))
    client = MlflowClient(tracking_uri=uri)
    client.set_tag(first, COMPLETE_TAG, "false")  # as if the export had died halfway
    second = to_mlflow(record, uri)
    experiment = client.get_experiment_by_name("simknot/export-smoke")
    live = client.search_runs([experiment.experiment_id])
    assert second != first and len(live) == 5  # the half-done one and its children deleted


def test_tensorboard_event_files_hold_every_seed_and_the_mean(folder: Path, tmp_path: Path) -> None:
    from tbparse import SummaryReader

    record = simknot.load_folder(folder)
    root = to_tensorboard(record, tmp_path / "tb")
    scalars = SummaryReader(str(root), extra_columns={"dir_name"}).scalars
    runs = set(scalars["dir_name"])
    assert "1-ip-again/simknot/seed-0" in runs and "1-ip-again/sac/mean" in runs
    assert "eq_6_1" in runs
    seeds = [scalars[scalars["dir_name"] == f"1-ip-again/simknot/seed-{s}"] for s in (0, 1)]
    mean = scalars[scalars["dir_name"] == "1-ip-again/simknot/mean"]
    expected = (seeds[0]["value"].to_numpy() + seeds[1]["value"].to_numpy()) / 2
    assert list(mean["value"]) == pytest.approx(list(expected), rel=1e-6)
    to_tensorboard(record, tmp_path / "tb")  # a re-export replaces, it does not add
    again = SummaryReader(str(root), extra_columns={"dir_name"}).scalars
    assert len(again) == len(scalars)


def test_the_command_exports_a_folder_and_refuses_bad_input_in_one_line(
    folder: Path, tmp_path: Path
) -> None:
    done = simknot_cli("export", "tensorboard", "--from", str(folder), "--logdir",
                       str(tmp_path / "tb"))  # fmt: skip
    assert done.returncode == 0 and json.loads(done.stdout)["logdir"].endswith("export-smoke")
    both = simknot_cli("export", "mlflow", "3", "--from", str(folder), "--tracking-uri", "x")
    missing = simknot_cli("export", "mlflow", "--from", str(tmp_path), "--tracking-uri", "x")
    for refused in (both, missing):
        assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1
    assert "not both" in both.stderr and "no summary.json" in missing.stderr
