"""Benchmark: a finished sequence into DataFrames through ``simknot.Client``, and into MLflow.

Starts ``simknot serve`` (the embedded default) on a fresh data dir, runs a ``--steps``-step,
``--seeds``-seed sequence at ``--budget`` (``smoke`` by default; alternating InvertedPendulum
dense and InvertedDoublePendulum, so each step has a source), then times, ``--repeats`` times each:

* ``curves_frame``: every step's transfer and scratch curves read into one long DataFrame
  (the issue's bar: at most 1 s);
* ``similarity_frame`` and ``steps_frame``;
* ``record``: everything the export reads (curves at full resolution, the figures);
* ``to_mlflow``: the export into a fresh SQLite-backed MLflow, and the read-back of every
  nested run's ``return`` history through ``MlflowClient``;
* ``mlflow_own_logging``: the reference, the export's content (nested runs, params, every
  metric point, the figures) logged the way an MLflow user would, ``mlflow.log_metric`` per
  point inside nested ``mlflow.start_run``.

Prints one JSON document. ``python bench/client_frames.py --steps 6 --seeds 3``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import simknot
from simknot.export import step_params, step_series, to_mlflow
from simknot.local import LocalSystem
from workers.core.run_info import run_metadata

TASKS = (
    {"name": "ip-dense", "env_id": "InvertedPendulum-v5", "reward": "dense"},
    {"name": "idp", "env_id": "InvertedDoublePendulum-v5"},
)


def timed(call: Any, repeats: int) -> dict[str, Any]:
    seconds = []
    for _ in range(repeats):
        started = time.perf_counter()
        call()
        seconds.append(time.perf_counter() - started)
    return {"median_s": round(statistics.median(seconds), 4), "max_s": round(max(seconds), 4)}


def mlflow_own_logging(record: simknot.SequenceRecord, uri: str, artifacts: Path) -> int:
    """The export's content through MLflow's fluent API, the way its users log.

    The same nested runs, params and metric points as ``to_mlflow`` writes, with
    ``mlflow.log_params`` per run and ``mlflow.log_metric`` per point, and the figures as
    artifacts of the parent; the number of points logged.
    """
    import mlflow

    mlflow.set_tracking_uri(uri)
    mlflow.create_experiment("reference", artifact_location=artifacts.as_uri())
    mlflow.set_experiment("reference")
    logged = 0
    with mlflow.start_run(run_name=record.name), tempfile.TemporaryDirectory() as tmp:
        for name, content in record.figures.items():
            (Path(tmp) / name).write_bytes(content)
        mlflow.log_artifacts(tmp, "figures")
        for step in record.steps:
            for index, seed in enumerate(record.seeds):
                with mlflow.start_run(run_name=f"{step['position']} seed {seed}", nested=True):
                    mlflow.log_params(step_params(record, step, seed))
                    for key, points in step_series(record, step, index).items():
                        for at, value in points:
                            mlflow.log_metric(key, value, step=at)
                            logged += 1
    return logged


def export_and_read_back(record: simknot.SequenceRecord, uri: str, artifacts: Path) -> int:
    from mlflow import MlflowClient

    parent = to_mlflow(record, uri, artifact_location=str(artifacts))
    client = MlflowClient(tracking_uri=uri)
    experiment = client.get_run(parent).info.experiment_id
    children = client.search_runs([experiment], f"tags.`mlflow.parentRunId` = '{parent}'")
    return sum(
        len(client.get_metric_history(child.info.run_id, key))
        for child in children
        for key in child.data.metrics
    )


def budget_value(text: str) -> Any:
    """A profile name (``smoke``) or a JSON override object."""
    return json.loads(text) if text.lstrip().startswith("{") else text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--budget", type=budget_value, default="smoke",
        help='the sequence\'s budget, as JSON (default "smoke"; e.g. {"profile": "smoke", '
        '"eval_every": 50} for longer curves)',
    )  # fmt: skip
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    with tempfile.TemporaryDirectory(prefix="simknot-client-bench-") as tmp:
        with LocalSystem(Path(tmp) / "data", env) as system:
            system.start_serve()
            client = simknot.Client(system.url, system.token)
            body = {"name": "bench", "budget": args.budget, "seeds": list(range(args.seeds)),
                    "tasks": [TASKS[i % 2] for i in range(args.steps)]}  # fmt: skip
            started = time.perf_counter()
            done = client.wait(client.submit_sequence(body)["id"], progress=False, poll=1.0)
            sequence_s = time.perf_counter() - started
            sid = done["id"]
            curves = client.curves_frame(sid)
            record = client.record(sid)
            report: dict[str, Any] = {
                "config": vars(args) | {"out": str(args.out) if args.out else None},
                "sequence": {"steps": args.steps, "seeds": args.seeds,
                             "wall_s": round(sequence_s, 1), "curve_points": len(curves),
                             "runs": int(curves["run_id"].nunique())},
                "curves_frame": timed(lambda: client.curves_frame(sid), args.repeats),
                "similarity_frame": timed(lambda: client.similarity_frame(sid), args.repeats),
                "steps_frame": timed(lambda: client.steps_frame(sid), args.repeats),
                "record": timed(lambda: client.record(sid), args.repeats),
            }  # fmt: skip
            client.close()
        mlflow_dir = Path(tmp) / "mlflow"
        mlflow_dir.mkdir()
        started = time.perf_counter()
        read_back = export_and_read_back(
            record, f"sqlite:///{mlflow_dir}/export.db", mlflow_dir / "artifacts"
        )
        report["to_mlflow_and_read_back"] = {"seconds": round(time.perf_counter() - started, 2),
                                             "points_read_back": read_back}  # fmt: skip
        started = time.perf_counter()
        logged = mlflow_own_logging(
            record, f"sqlite:///{mlflow_dir}/own.db", mlflow_dir / "own-artifacts"
        )
        report["mlflow_own_logging"] = {"seconds": round(time.perf_counter() - started, 2),
                                        "points": logged}  # fmt: skip
    report["goal"] = {"curves_frame_max_s": 1.0,
                      "met": report["curves_frame"]["max_s"] <= 1.0}  # fmt: skip
    report["run"] = run_metadata(kind="bench-client-frames")
    text = json.dumps(report, indent=2)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
