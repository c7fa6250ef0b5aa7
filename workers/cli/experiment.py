"""``simknot experiment``: the seed's experiments (and the realised-transfer matrix) offline."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from workers.cli.arguments import (
    add_transfer_mode_argument,
    existing_dir,
    json_object,
    new_run_folder,
    positive,
)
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
    tables = kinds.add_parser(
        "value-tables",
        help="Tables 4.2-4.4: Chapter 4's similarity and Q transfer on the six discrete tasks",
        description="Learn two Q tables per task (Table 4.1's six tasks), score every target "
        "twin against every source (Table 4.2), rank the sources (Table 4.3), and transfer "
        "from every other source against learning from scratch (Table 4.4). Writes "
        "tables.json and tables.md (the seed's numbers beside ours) into --out.",
    )
    tables.add_argument(
        "--episodes", type=positive, default=300_000, help="per run (the seed: 300,000)"
    )
    tables.add_argument("--eval-every", type=positive, default=100)
    tables.add_argument("--eval-episodes", type=positive, default=10)
    tables.add_argument("--twin-seeds", default="0,1", help="the two seeds of each task's twins")
    tables.add_argument("--seeds", default="2", help="seeds of the transfer and scratch runs")
    tables.add_argument(
        "--tasks", default="FL,F8,TA,AC,MC,PE", help="a subset of FL,F8,TA,AC,MC,PE"
    )
    tables.add_argument("--out", type=Path, required=True)
    tables.set_defaults(handler=run_value_tables)
    matrix = kinds.add_parser(
        "transfer-matrix",
        help="does the similarity predict transfer? every target × every forced source",
        description="For each target (by default every entry's task), run Algorithm 1 once "
        "per entry with that entry forced as the source, and once from scratch, on the same "
        "seeds; report Eq. 5.12 beside the realised Eq. 6.1, Spearman's rho and the regret of "
        "SimKnoT's choice per target. Writes matrix.json, matrix.md and matrix.png into --out.",
    )
    matrix.add_argument("--kb", type=existing_dir, required=True, help="a knowledge base")
    matrix.add_argument(
        "--targets", default=None, help="comma-separated entry labels whose tasks are targets"
    )
    matrix.add_argument("--budget", default="cpu", help="a profile or a JSON object")
    add_transfer_mode_argument(matrix)
    matrix.add_argument("--seeds", default="0,1,2", help="target seeds (default 0,1,2)")
    matrix.add_argument("--out", type=Path, required=True)
    matrix.set_defaults(handler=run_transfer_matrix)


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


def _seed_list(text: str, option: str) -> list[int]:
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError as exc:
        raise CliError(f"{option} must be comma-separated integers, not {text!r}") from exc
    if not seeds:
        raise CliError(f"{option} needs at least one seed")
    return seeds


def run_value_tables(args: argparse.Namespace) -> int:
    """Execute ``simknot experiment value-tables``."""
    from tqdm import tqdm

    from workers.core.run_info import write_run_record
    from workers.core.tabular.qlearning import QLearningConfig
    from workers.core.value_tables import SEED_TASKS, runs_in, value_tables
    from workers.reports.value_tables import render_value_tables

    names = [n.strip() for n in args.tasks.split(",") if n.strip()]
    if unknown := [n for n in names if n not in SEED_TASKS]:
        raise CliError(f"unknown tasks {', '.join(unknown)}; use {', '.join(SEED_TASKS)}")
    if len(names) < 2:
        raise CliError("--tasks needs at least two tasks")
    twins = _seed_list(args.twin_seeds, "--twin-seeds")
    if len(twins) != 2 or twins[0] == twins[1]:
        raise CliError("--twin-seeds takes two different seeds")
    seeds = _seed_list(args.seeds, "--seeds")
    config = QLearningConfig(
        episodes=args.episodes, eval_every=args.eval_every, eval_episodes=args.eval_episodes
    )
    out = new_run_folder(args.out)
    write_run_record(
        out, kind="value-tables", tasks=names, config=config.to_dict(), twin_seeds=twins,
        seeds=seeds,
    )  # fmt: skip
    bar = tqdm(total=runs_in(names), unit="run", file=sys.stderr, desc="value tables")

    def advance(label: str) -> None:
        bar.set_postfix_str(label)
        bar.update(1)

    try:
        tables = value_tables(
            {n: SEED_TASKS[n] for n in names}, config, (twins[0], twins[1]), seeds, advance
        )
    finally:
        bar.close()
    (out / "tables.json").write_text(json.dumps(tables.to_dict(), indent=2))
    (out / "tables.md").write_text(render_value_tables(tables))
    print(json.dumps({"out": str(out), "rankings": tables.to_dict()["rankings"]}))
    return 0


def entry_label(entry: Any) -> str:
    """An entry's label: its ``label``/``name`` metadata, else its env id (and reward)."""
    task = entry.meta["task"]
    default = task["env_id"] + (
        "" if task.get("reward", "default") == "default" else "-" + task["reward"]
    )
    return str(entry.meta.get("label") or entry.meta.get("name") or default)


def run_transfer_matrix(args: argparse.Namespace) -> int:
    """Execute ``simknot experiment transfer-matrix``."""
    import torch
    from tqdm import tqdm

    from contract.budgets import with_transfer_mode
    from workers.core.envs import TaskSpec
    from workers.core.knowledge import KnowledgeBase
    from workers.core.run_info import write_run_record
    from workers.core.transfer.matrix import transfer_matrix
    from workers.reports.transfer_matrix import transfer_matrix_figure, transfer_matrix_markdown

    torch.set_num_threads(1)
    budget: Any = json_object(args.budget) if args.budget.lstrip().startswith("{") else args.budget
    try:
        budget = with_transfer_mode(budget, args.transfer_mode)
    except ValueError as exc:
        raise CliError(str(exc)) from exc
    seeds = _seed_list(args.seeds, "--seeds")
    entries = KnowledgeBase(args.kb).entries("continuous")
    if not entries:
        raise CliError(f"{args.kb} has no continuous entries")
    sources: dict[str, Any] = {}
    for entry in entries:
        label = entry_label(entry)
        sources[label if label not in sources else f"{label}#{entry.id}"] = entry
    wanted = list(sources) if args.targets is None else [t.strip() for t in args.targets.split(",")]
    if unknown := [t for t in wanted if t not in sources]:
        raise CliError(
            f"--targets: unknown {', '.join(unknown)}; the entries are {', '.join(sources)}"
        )
    targets = {t: TaskSpec.from_dict(sources[t].meta["task"]) for t in wanted}
    out = new_run_folder(args.out)
    write_run_record(
        out, kind="transfer-matrix", kb=str(args.kb), budget=budget, seeds=seeds,
        targets=wanted, sources={k: e.id for k, e in sources.items()},
    )  # fmt: skip
    bar = tqdm(total=len(targets) * (len(sources) + 1), unit="run", file=sys.stderr, desc="matrix")

    def advance(target: str, source: str) -> None:
        bar.set_postfix_str(f"{target} <- {source}")
        bar.update(1)

    try:
        matrix = transfer_matrix(targets, sources, budget, seeds, on_pair=advance)
    except ValueError as exc:
        raise CliError(str(exc)) from exc
    finally:
        bar.close()
    (out / "matrix.json").write_text(json.dumps(matrix, indent=2))
    (out / "matrix.md").write_text(transfer_matrix_markdown(matrix))
    transfer_matrix_figure(matrix, out / "matrix.png", "realised transfer")
    summary = {
        k: matrix[k]
        for k in ("mean_spearman", "mean_regret", "mean_random_choice_regret", "chosen_is_best",
                  "random_choice_is_best", "targets")
    }  # fmt: skip
    print(json.dumps({"out": str(out), **summary}))
    return 0
