"""``simknot submit``, ``status``, ``matrix`` and ``cancel``: the service's users' commands.

They talk to the service at ``--api-url`` (``$SIMKNOT_API_URL``, else http://127.0.0.1:8000)
with the user token from ``$SIMKNOT_API_TOKEN``, else ``<data-dir>/api-token``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from simknot.sequence_files import SequenceFileError, load_sequence_file, sequence_body
from workers.cli.arguments import existing_file
from workers.cli.errors import CliError

TERMINAL = ("succeeded", "failed", "cancelled")


def _connection_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--api-url",
        default=None,
        help="the service (default $SIMKNOT_API_URL or http://127.0.0.1:8000)",
    )
    parser.add_argument(
        "--data-dir",
        type=Path,
        default=Path(os.environ.get("SIMKNOT_DATA_DIR", "data")),
        help="where api-token is (default ./data)",
    )


def add_parsers(commands: Any) -> None:
    """Register ``submit``, ``status``, ``matrix`` and ``cancel``."""
    submit = commands.add_parser(
        "submit",
        help="submit a lifelong sequence (YAML) and follow it to the end",
        description="POST the sequence in FILE (the body of POST /sequences with tasks "
        "inline; see examples/), show a progress bar until it ends, then print the "
        "similarity rows and the per-task results (JSON summary as the last line).",
    )
    submit.add_argument("file", type=existing_file, help="a sequence file (.yaml)")
    submit.add_argument("--no-wait", action="store_true", help="print the id and return")
    submit.add_argument("--poll", type=float, default=1.0, help="seconds between polls")
    _connection_options(submit)
    submit.set_defaults(handler=run_submit)
    status = commands.add_parser("status", help="a sequence's status and steps, as JSON")
    status.add_argument("id", type=int, help="a sequence id (a job id with --job)")
    status.add_argument("--job", action="store_true", help="ID is a job")
    _connection_options(status)
    status.set_defaults(handler=run_status)
    matrix = commands.add_parser(
        "matrix",
        help="a sequence's similarity matrix (JSON, --csv, or --png FILE)",
    )
    matrix.add_argument("id", type=int, help="a sequence id (a matrix id with --matrix)")
    matrix.add_argument("--matrix", action="store_true", help="ID is a similarity matrix")
    matrix.add_argument("--csv", action="store_true", help="print CSV instead of JSON")
    matrix.add_argument("--png", type=Path, default=None, help="write the heatmap here")
    _connection_options(matrix)
    matrix.set_defaults(handler=run_matrix)
    cancel = commands.add_parser("cancel", help="cancel a sequence (or a job with --job)")
    cancel.add_argument("id", type=int)
    cancel.add_argument("--job", action="store_true", help="ID is a job")
    _connection_options(cancel)
    cancel.set_defaults(handler=run_cancel)


class Api:
    """A user's client of the service; every error becomes a one-line ``CliError``."""

    def __init__(self, args: argparse.Namespace) -> None:
        import httpx

        url = args.api_url or os.environ.get("SIMKNOT_API_URL", "http://127.0.0.1:8000")
        token = os.environ.get("SIMKNOT_API_TOKEN")
        if not token:
            path = args.data_dir / "api-token"
            if not path.exists():
                raise CliError(
                    "no token: set SIMKNOT_API_TOKEN or point --data-dir at the folder "
                    f"holding api-token (looked for {path})"
                )
            token = path.read_text(errors="replace").strip()
            if not token:
                raise CliError(f"{path} is empty: put the service's user token in it")
        self.http = httpx.Client(
            base_url=url.rstrip("/") + "/api/v1",
            headers={"Authorization": f"Bearer {token}"},
            timeout=60,
        )
        self.url = url

    def call(self, method: str, path: str, **kwargs: Any) -> Any:
        """A request; the response (or a one-line error)."""
        import httpx

        try:
            response = self.http.request(method, path, **kwargs)
        except httpx.HTTPError as exc:
            raise CliError(f"cannot reach the service at {self.url}: {exc}") from exc
        if response.status_code >= 400:
            try:
                detail = response.json().get("detail", response.text)
            except ValueError:
                detail = response.text
            raise CliError(f"{response.status_code}: {detail}")
        return response


def run_submit(args: argparse.Namespace) -> int:
    """Execute ``simknot submit``."""
    try:
        body = sequence_body(load_sequence_file(args.file))
    except SequenceFileError as exc:
        raise CliError(str(exc)) from exc
    api = Api(args)
    created = api.call("POST", "/sequences", json=body).json()
    print(
        f"simknot submit: sequence {created['id']} (job {created['job_id']}, "
        f"knowledge base {created['knowledge_base_id']})",
        file=sys.stderr,
    )
    if args.no_wait:
        print(json.dumps(created))
        return 0
    sequence = follow(api, created["id"], created["job_id"], len(body["tasks"]), args.poll)
    report(sequence)
    return 0 if sequence["status"] == "succeeded" else 1


def follow(api: Api, sequence_id: int, job_id: int, n_tasks: int, poll: float) -> dict[str, Any]:
    """Poll until the sequence ends, with a progress bar on stderr."""
    from tqdm import tqdm

    bar = tqdm(
        total=1000,
        unit="‰",
        file=sys.stderr,
        desc="queued",
        bar_format="{desc:<40} {bar} {percentage:3.0f}% [{elapsed}]",
    )
    try:
        while True:
            sequence = api.call("GET", f"/sequences/{sequence_id}").json()
            job = api.call("GET", f"/jobs/{job_id}").json()
            done = sum(s["status"] == "succeeded" for s in sequence["steps"])
            step = min(done + 1, n_tasks)
            bar.set_description_str(f"step {step}/{n_tasks} {job['phase'] or job['status']}")
            bar.n = int(1000 * job["progress"])
            bar.refresh()
            if sequence["status"] in TERMINAL:
                return dict(sequence)
            time.sleep(poll)
    finally:
        bar.close()


def report(sequence: dict[str, Any]) -> None:
    """Similarity rows and per-task results, then a JSON summary as the last line."""
    print(
        f"sequence {sequence['id']}: {sequence['status']}"
        + (f" ({sequence['error']})" if sequence["error"] else "")
    )
    for step in sequence["steps"]:
        row = (
            ", ".join(f"entry {k}: {v:.4g}" for k, v in step["similarity"].items())
            or "(empty knowledge base)"
        )
        ratio = step["total_reward_ratio"]
        print(
            f"  step {step['position']} task {step['task_id']}: {step['status']}; "
            f"similarity {row}; source {step['source_entry_id']}; "
            f"Eq. 6.1 ratio {'n/a' if ratio is None else f'{ratio:+.3f}'}; entry {step['entry_id']}"
        )
    print(
        json.dumps(
            {k: sequence[k] for k in ("id", "status", "error", "similarity_matrix_id", "steps")}
        )
    )


def run_status(args: argparse.Namespace) -> int:
    """Execute ``simknot status``."""
    api = Api(args)
    path = f"/jobs/{args.id}" if args.job else f"/sequences/{args.id}"
    print(json.dumps(api.call("GET", path).json(), indent=2))
    return 0


def run_matrix(args: argparse.Namespace) -> int:
    """Execute ``simknot matrix``."""
    api = Api(args)
    matrix_id = args.id
    if not args.matrix:
        matrix_id = api.call("GET", f"/sequences/{args.id}").json()["similarity_matrix_id"]
    path = f"/similarity-matrices/{matrix_id}"
    if args.png is not None:
        args.png.write_bytes(api.call("GET", path, headers={"Accept": "image/png"}).content)
        print(f"simknot matrix: heatmap written to {args.png}", file=sys.stderr)
    if args.csv:
        print(api.call("GET", path, headers={"Accept": "text/csv"}).text, end="")
    elif args.png is None:
        print(json.dumps(api.call("GET", path).json(), indent=2))
    return 0


def run_cancel(args: argparse.Namespace) -> int:
    """Execute ``simknot cancel``."""
    api = Api(args)
    path = f"/jobs/{args.id}/cancel" if args.job else f"/sequences/{args.id}/cancel"
    body = api.call("POST", path).json()
    print(json.dumps({"id": body["id"], "status": body["status"]}))
    return 0
