"""``simknot export mlflow|tensorboard``: a sequence into the user's own tracker.

The sequence comes from the service (``SEQUENCE_ID``, with ``--api-url`` / ``--token`` or the
environment) or from an offline ``simknot lifelong`` folder (``--from FOLDER``); both are read
into one ``simknot.SequenceRecord`` and written by ``simknot.export``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from workers.cli.errors import CliError


def add_parser(commands: Any) -> None:
    """Register ``export`` and its two targets."""
    export = commands.add_parser(
        "export",
        help="export a sequence to MLflow or TensorBoard",
        description="Write a sequence (from the service, or --from an offline folder) into "
        "MLflow (one parent run, a nested run per step and seed) or TensorBoard event files.",
    )
    targets = export.add_subparsers(
        dest="target", required=True, metavar="TARGET", parser_class=type(export)
    )
    for name, option, what in (
        ("mlflow", "--tracking-uri", "an MLflow tracking URI (sqlite:///mlflow.db, file:..., http://...)"),
        ("tensorboard", "--logdir", "the folder TensorBoard reads"),
    ):  # fmt: skip
        target = targets.add_parser(name, help=f"into {name}")
        target.add_argument("sequence_id", nargs="?", type=int, help="a sequence of the service")
        target.add_argument("--from", dest="folder", type=Path, help="an offline run folder")
        target.add_argument(option, dest="destination", required=True, help=what)
        if name == "mlflow":
            target.add_argument("--experiment", help="the experiment (default simknot/<name>)")
            target.add_argument(
                "--artifact-location",
                help="where a new experiment keeps its artifacts (MLflow's default: ./mlruns)",
            )
        target.add_argument(
            "--url", "--api-url", dest="api_url", default=None,
            help="the service (default $SIMKNOT_URL, else $SIMKNOT_API_URL, else 127.0.0.1:8000)",
        )  # fmt: skip
        target.add_argument("--token", default=None, help="the user token ($SIMKNOT_API_TOKEN)")
        target.add_argument(
            "--data-dir", type=Path, default=Path(os.environ.get("SIMKNOT_DATA_DIR", "data")),
            help="where api-token is, when no token is given (default ./data)",
        )  # fmt: skip
        target.set_defaults(handler=run_export)


def _record(args: argparse.Namespace) -> Any:
    import simknot

    if (args.sequence_id is None) == (args.folder is None):
        raise CliError("give a SEQUENCE_ID of the service or --from FOLDER, not both")
    if args.folder is not None:
        if not (args.folder / "summary.json").is_file():
            raise CliError(f"{args.folder} is not a simknot lifelong run (no summary.json)")
        return simknot.load_folder(args.folder)
    try:
        with simknot.Client(args.api_url, args.token, data_dir=args.data_dir) as client:
            return client.record(args.sequence_id)
    except simknot.ApiError as exc:
        raise CliError(str(exc)) from exc


def run_export(args: argparse.Namespace) -> int:
    """Execute ``simknot export``."""
    from simknot import export

    record = _record(args)
    if args.target == "mlflow":
        try:
            run_id = export.to_mlflow(
                record, args.destination, args.experiment, args.artifact_location
            )
        except ImportError as exc:
            raise CliError("MLflow export needs mlflow: pip install mlflow") from exc
        print(json.dumps({"tracking_uri": args.destination, "parent_run_id": run_id}))
    else:
        try:
            folder = export.to_tensorboard(record, args.destination)
        except ImportError as exc:
            raise CliError("TensorBoard export needs tensorboard: pip install tensorboard") from exc
        print(json.dumps({"logdir": str(folder)}))
    return 0
