"""``simknot lifelong``: one sequence offline (no server), with a report and figures."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from workers.cli.arguments import existing_file, new_run_folder, seed_list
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
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``simknot lifelong``."""
    import torch
    import yaml
    from tqdm import tqdm

    from workers.core.envs import TaskSpec
    from workers.core.knowledge import KnowledgeBase
    from workers.core.lifelong import LifelongTask, run_lifelong
    from workers.core.run_info import write_run_record
    from workers.core.sac import ProgressEvent
    from workers.reports.writer import write_report

    torch.set_num_threads(1)
    try:
        document = yaml.safe_load(args.sequence.read_text())
    except yaml.YAMLError as exc:
        raise CliError(f"{args.sequence} is not valid YAML: {exc}") from exc
    if not isinstance(document, dict) or not document.get("tasks"):
        raise CliError("a sequence file is a mapping with a non-empty tasks list")
    try:
        tasks = [
            LifelongTask(
                t.get("name", t["env_id"]),
                TaskSpec.from_dict(t),
                t.get("threshold"),
            )
            for t in document["tasks"]
        ]
    except (KeyError, TypeError, ValueError) as exc:
        raise CliError(f"bad task in {args.sequence}: {exc}") from exc
    budget = args.budget or document.get("budget", "cpu")
    if isinstance(budget, str) and budget.lstrip().startswith("{"):
        budget = json.loads(budget)
    seeds = args.seeds or document.get("seeds", [0])
    method = document.get("method", "simknot")
    out = new_run_folder(args.out)
    kb_dir = args.kb or (
        Path(document["knowledge_base"])
        if isinstance(document.get("knowledge_base"), str)
        else out / "kb"
    )
    header = {
        "name": document.get("name", args.sequence.stem),
        "method": method,
        "budget": budget,
        "seeds": seeds,
        "kb": str(kb_dir),
        "guard": bool(document.get("guard", False) if args.guard is None else args.guard),
        "discrete_similarity": args.discrete_similarity
        or document.get("discrete_similarity")
        or "state",
    }
    if header["discrete_similarity"] not in ("state", "action"):
        raise CliError("discrete_similarity must be 'state' or 'action'")
    write_run_record(
        out,
        kind="lifelong",
        sequence=str(args.sequence),
        **header,
        tasks=[{"name": t.name, **t.spec.to_dict()} for t in tasks],
    )
    bar = tqdm(total=len(tasks), unit="task", file=sys.stderr, desc="lifelong")

    def events(position: int, name: str) -> Any:
        def on(event: Any) -> None:
            if isinstance(event, ProgressEvent):
                bar.set_description(
                    f"task {position} {name} {event.phase} {event.done}/{event.total}"
                )

        return on

    try:
        results = run_lifelong(
            tasks,
            KnowledgeBase(kb_dir),
            method,
            budget,
            seeds,
            baseline=document.get("baseline", True),
            callback=events,
            on_step=lambda _: bar.update(1),
            guard=header["guard"],
            discrete_similarity=header["discrete_similarity"],
        )
    except ValueError as exc:
        raise CliError(str(exc)) from exc
    finally:
        bar.close()
    summary = write_report(results, out, method, header)
    print(
        json.dumps(
            {
                "out": str(out),
                "total_reward_ratio_sum": summary["total_reward_ratio_sum"],
                "steps": [
                    {
                        "task": s["task"]["name"],
                        "chosen_entry": s["chosen_entry"],
                        "total_reward_ratio": s["metrics"].get("total_reward_ratio"),
                    }
                    for s in summary["steps"]
                ],
            }
        )
    )
    return 0
