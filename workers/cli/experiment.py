"""``simknot experiment source-selection``: the Table 6.1 protocol on an offline knowledge base."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from workers.cli.arguments import existing_dir, json_object, new_run_folder, positive
from workers.cli.errors import CliError


def add_parser(commands: Any) -> None:
    """Register ``simknot experiment``."""
    experiment = commands.add_parser("experiment", help="the seed's experiments, offline")
    kinds = experiment.add_subparsers(
        dest="experiment", required=True, metavar="EXPERIMENT", parser_class=type(experiment)
    )
    selection = kinds.add_parser(
        "source-selection",
        help="Table 6.1: how often each entry is chosen per target across random orders",
        description="Present every entry's task as a target (--instances times each) in "
        "--permutations random orders; sample, align and score each against the knowledge "
        "base and record the chosen entry. Writes selection.json and table.md into --out.",
    )
    selection.add_argument("--kb", type=existing_dir, required=True, help="a knowledge base")
    selection.add_argument("--permutations", type=positive, default=10)
    selection.add_argument("--instances", type=positive, default=2)
    selection.add_argument("--budget", default="cpu", help="a profile or a JSON object")
    selection.add_argument("--seed", type=int, default=0)
    selection.add_argument("--out", type=Path, required=True)
    selection.set_defaults(handler=run_source_selection)


def run_source_selection(args: argparse.Namespace) -> int:
    """Execute ``simknot experiment source-selection``."""
    import torch
    from tqdm import tqdm

    from workers.core.knowledge import KnowledgeBase
    from workers.core.run_info import write_run_record
    from workers.core.selection import selection_counts, source_selection

    torch.set_num_threads(1)
    budget: Any = json_object(args.budget) if args.budget.lstrip().startswith("{") else args.budget
    entries = KnowledgeBase(args.kb).entries()
    if len(entries) < 2:
        raise CliError(f"{args.kb} has {len(entries)} entries; the protocol needs at least 2")
    out = new_run_folder(args.out)
    write_run_record(
        out,
        kind="source-selection",
        kb=str(args.kb),
        budget=budget,
        seed=args.seed,
        permutations=args.permutations,
        instances=args.instances,
    )
    total = args.permutations * args.instances * len(entries)
    bar = tqdm(total=total, unit="target", file=sys.stderr, desc="source selection")
    try:
        choices = source_selection(
            entries,
            args.permutations,
            budget,
            args.seed,
            args.instances,
            on_choice=lambda _: bar.update(1),
        )
    except ValueError as exc:
        raise CliError(str(exc)) from exc
    finally:
        bar.close()
    counts = selection_counts(choices)
    names = {e.id: e.meta.get("name") or e.meta["task"]["env_id"] for e in entries}
    (out / "selection.json").write_text(
        json.dumps(
            {"counts": counts, "names": names, "choices": [vars(c) for c in choices]}, indent=2
        )
    )
    header = "| target \\ chosen | " + " | ".join(names[e.id] for e in entries) + " |"
    lines = [header, "|" + " --- |" * (len(entries) + 1)]
    for entry in entries:
        row = counts.get(entry.id, {})
        lines.append(
            f"| {names[entry.id]} | " + " | ".join(str(row.get(e.id, 0)) for e in entries) + " |"
        )
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print(json.dumps({"out": str(out), "counts": counts, "names": names}))
    return 0
