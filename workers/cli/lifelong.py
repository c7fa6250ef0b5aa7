"""``simknot lifelong``: one sequence offline (no server), with a report and figures."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from contract.specs import SequenceOptions
from workers.cli.arguments import (
    add_transfer_mode_argument,
    existing_file,
    new_run_folder,
    positive,
    seed_list,
)
from workers.cli.errors import CliError


def add_parser(commands: Any) -> None:
    """Register ``simknot lifelong``."""
    parser = commands.add_parser(
        "lifelong",
        help="run a lifelong sequence offline and write report.md, summary.json and figures",
        description="Learn the tasks of a sequence file in order over a growing knowledge "
        "base (a folder), with the scratch baseline, Eq. 6.1 and the forgetting check; write "
        "report.md, summary.json and PNG figures (similarity heatmap, learning curves, "
        "Eq. 6.1 bars) into --out. The JSON summary is the last line of stdout.",
    )
    parser.add_argument("--sequence", type=existing_file, required=True, help="a .yaml file")
    parser.add_argument("--budget", default=None, help="override the file's budget")
    parser.add_argument("--seeds", type=seed_list, default=None, help="override the seeds")
    add_transfer_mode_argument(parser)
    parser.add_argument(
        "--kb",
        type=Path,
        default=None,
        help="knowledge base folder (default: <out>/kb, or the file's path)",
    )
    parser.add_argument("--out", type=Path, required=True, help="the run folder to create")
    parser.add_argument(
        "--guard",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="learn from scratch when no entry beats the null score (default: the file's)",
    )
    parser.add_argument(
        "--discrete-similarity",
        choices=("state", "action"),
        default=None,
        help="which Chapter 4 score chooses a discrete target's source (default: the "
        "file's, else state)",
    )
    parser.add_argument(
        "--concurrent-baseline",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="train each continuous step's scratch baseline in a second process beside its "
        "transfer run (default: the file's, else when a core is spare and the task has at "
        "least 5,000 steps)",
    )
    parser.add_argument(
        "--baselines",
        default=None,
        help="folder of scratch baselines reused across runs with the same task, seeds, "
        "budget and code version, and kept for later ones (default: "
        "$XDG_CACHE_HOME/simknot/baselines; 'none': train every baseline, keep none)",
    )
    parser.add_argument(
        "--processes",
        type=positive,
        default=None,
        help="processes that align a target's (seed, entry) pairs at once (default: one per "
        "available CPU; 1: all in this process; the scores are the same)",
    )
    parser.set_defaults(handler=run)


@dataclass(frozen=True)
class SequenceFile:
    """A sequence file with the command line's overrides applied."""

    name: str
    tasks: list[Any]
    """``LifelongTask`` s, in order."""
    options: SequenceOptions
    seeds: tuple[int, ...]
    knowledge_base: Path | None
    """The file's knowledge-base folder, if it names one."""


def read_sequence_file(args: argparse.Namespace) -> SequenceFile:
    """Parse ``--sequence`` (defaults: ``contract.specs``) and apply the overrides.

    Raises:
        CliError: the file is not a sequence file (one line, exit 2).
    """
    import yaml

    from workers.core.envs import TaskSpec
    from workers.core.lifelong import LifelongTask

    try:
        document = yaml.safe_load(args.sequence.read_text())
    except yaml.YAMLError as exc:
        raise CliError(f"{args.sequence} is not valid YAML: {exc}") from exc
    if not isinstance(document, dict) or not document.get("tasks"):
        raise CliError("a sequence file is a mapping with a non-empty tasks list")
    try:
        tasks = [
            LifelongTask(t.get("name", t["env_id"]), TaskSpec.from_dict(t), t.get("threshold"))
            for t in document["tasks"]
        ]
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        raise CliError(f"bad task in {args.sequence}: {exc}") from exc
    from contract.budgets import with_transfer_mode

    budget = _budget_argument(args.budget) or document.get("budget")
    try:  # a file's top-level transfer_mode, or --transfer-mode, goes into its budget
        budget = with_transfer_mode(budget, document.get("transfer_mode"))
        budget = with_transfer_mode(budget, args.transfer_mode)
    except ValueError as exc:
        raise CliError(f"{args.sequence}: {exc}") from exc
    overrides = {
        "budget": budget,
        "guard": args.guard,
        "discrete_similarity": args.discrete_similarity,
        "concurrent_baseline": args.concurrent_baseline,
        "reuse_baselines": False if args.baselines == "none" else None,
    }
    chosen = {key: document[key] for key in SequenceOptions.model_fields if key in document}
    chosen |= {key: value for key, value in overrides.items() if value is not None}
    try:
        options = SequenceOptions.model_validate(chosen)
    except ValidationError as exc:
        error = exc.errors()[0]
        field = ".".join(str(part) for part in error["loc"])
        raise CliError(f"{args.sequence}: {field}: {error['msg']}") from exc
    kb = document.get("knowledge_base")
    return SequenceFile(
        document.get("name", args.sequence.stem), tasks, options,
        tuple(args.seeds or document.get("seeds", [0])),
        Path(kb) if isinstance(kb, str) else None,
    )  # fmt: skip


def _baseline_store(argument: str | None, reuse: bool) -> Any:
    """The ``--baselines`` folder as a store (``None``: reuse is off)."""
    from workers.core.lifelong.baseline import FolderBaselines, default_cache_dir

    if not reuse or argument == "none":
        return None
    return FolderBaselines(Path(argument) if argument else default_cache_dir())


def _budget_argument(value: str | None) -> Any:
    """``--budget``: a profile name or a JSON override object."""
    if value is not None and value.lstrip().startswith("{"):
        try:
            return json.loads(value)
        except json.JSONDecodeError as exc:
            raise CliError(f"--budget is not a JSON object: {exc}") from exc
    return value


def run(args: argparse.Namespace) -> int:
    """Execute ``simknot lifelong``."""
    import torch

    from workers.core.knowledge import KnowledgeBase
    from workers.core.lifelong import LifelongSettings, run_lifelong_in_folder
    from workers.core.run_info import write_run_record
    from workers.reports.writer import write_report, write_summary

    torch.set_num_threads(1)
    sequence = read_sequence_file(args)
    options = sequence.options
    out = new_run_folder(args.out)
    kb_dir = args.kb or sequence.knowledge_base or out / "kb"
    header = {
        "name": sequence.name, "method": options.method, "budget": options.budget,
        "seeds": list(sequence.seeds), "kb": str(kb_dir), "guard": options.guard,
        "discrete_similarity": options.discrete_similarity,
        "concurrent_baseline": options.concurrent_baseline,
        "reuse_baselines": options.reuse_baselines,
    }  # fmt: skip
    tasks = sequence.tasks
    write_run_record(
        out, kind="lifelong", sequence=str(args.sequence), **header,
        tasks=[{"name": t.name, **t.spec.to_dict()} for t in tasks],
    )  # fmt: skip
    settings = LifelongSettings(
        options.method, options.budget, sequence.seeds, options.baseline, options.guard,
        options.discrete_similarity, options.concurrent_baseline, options.reuse_baselines,
    )  # fmt: skip
    baselines = _baseline_store(args.baselines, options.reuse_baselines)
    finished: list[Any] = []
    with _progress_bar(len(tasks)) as (on_event, tick):

        def on_step(result: Any) -> None:
            """Keep ``summary.json`` current: a run stopped later keeps its finished steps."""
            finished.append(result)
            write_summary(finished, out, header, complete=False)
            tick(result)

        try:
            results = run_lifelong_in_folder(
                tasks, KnowledgeBase(kb_dir), settings, on_event, on_step,
                baselines=baselines, processes=args.processes,
            )  # fmt: skip
        except ValueError as exc:
            raise CliError(str(exc)) from exc
    summary = write_report(results, out, options.method, header)
    steps = [
        {
            "task": s["task"]["name"],
            "chosen_entry": s["chosen_entry"],
            "total_reward_ratio": s["metrics"].get("total_reward_ratio"),
        }
        for s in summary["steps"]
    ]
    for s in summary["steps"]:
        warning = (s["metrics"].get("skill_check") or {}).get("warning")
        if warning is not None:
            task = f"task {s['position']} ({s['task']['name']})"
            print(f"warning: {task}: {warning}", file=sys.stderr)
    total = summary["total_reward_ratio_sum"]
    print(json.dumps({"out": str(out), "total_reward_ratio_sum": total, "steps": steps}))
    return 0


@contextlib.contextmanager
def _progress_bar(n_tasks: int) -> Iterator[tuple[Any, Any]]:
    """A bar on stderr: one tick per task, the phase of the training in its description."""
    from tqdm import tqdm

    from workers.core.sac import ProgressEvent

    bar = tqdm(total=n_tasks, unit="task", file=sys.stderr, desc="lifelong")

    def on_event(run: Any, event: Any) -> None:
        if isinstance(event, ProgressEvent):
            done = f"{event.done}/{event.total}"
            bar.set_description(f"task {run.position} {run.role} {event.phase} {done}")

    try:
        yield on_event, lambda _: bar.update(1)
    finally:
        bar.close()
