"""``simknot transfer``: SimKnoT (or a baseline) on one target against an offline KB."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from workers.cli.arguments import (
    add_transfer_mode_argument,
    existing_dir,
    existing_file,
    json_object,
    new_run_folder,
    seed_list,
)
from workers.cli.errors import CliError
from workers.core.envs import REWARD_VARIANTS, TaskSpec

STEP_PHASES = ("sampling", "transfer", "training")


PRINTED_KEYS = (
    "method",
    "transfer_mode",
    "budget",
    "device",
    "seeds",
    "phases",
    "similarity",
    "chosen_entry",
    "transferred",
    "skill_check",
    "judge",
    "warm_start",
    "skill_ratios",
)
"""What the last line of stdout carries from the summary (``summary.json`` has it all)."""


def _budget(text: str) -> str | dict[str, Any]:
    if text.lstrip().startswith("{"):
        return json_object(text)
    return text


class PhaseProgressBar:
    """One bar over the run's env steps, named after the current phase."""

    def __init__(self, method: str, total_steps: int) -> None:
        from tqdm import tqdm

        self.method = method
        self.bar = tqdm(total=total_steps, unit="step", file=sys.stderr, desc=method)
        self.phase, self.base, self.done, self.total = "", 0, 0, 0

    def on_event(self, event: Any) -> None:
        """Follow ``ProgressEvent``s; ignore the rest."""
        from workers.core.sac import ProgressEvent

        if not isinstance(event, ProgressEvent):
            return
        if event.phase != self.phase or event.done < self.done:  # a new phase or segment
            if self.phase in STEP_PHASES:
                self.base += self.total
            self.phase = event.phase
        self.done, self.total = event.done, event.total
        self.bar.set_description(f"{self.method} {event.phase}")
        if event.phase in STEP_PHASES:
            self.bar.n = self.base + event.done
        else:
            self.bar.set_postfix_str(f"{event.done}/{event.total}")
        self.bar.refresh()

    def close(self) -> None:
        """Close the bar."""
        self.bar.close()


def add_parser(commands: Any) -> None:
    """Register ``simknot transfer``."""
    from workers.core.methods import METHODS

    parser = commands.add_parser(
        "transfer",
        help="learn a target task with SimKnoT or a baseline (no server)",
        description="Algorithms 1-2: sampling, alignment + similarity against every entry of "
        "the knowledge base, transfer from the most (simknot) or least (simknot-lss) similar "
        "entry, FBO, then SAC; or the baselines sac / sac-fbo at the same steps; or apgt, PPO "
        "biased by the nearest source critic through hand-coded state mappings. Writes a run "
        "folder and prints a JSON summary as the last line.",
    )
    parser.add_argument("--target-env", required=True, help="a registered Gymnasium id")
    parser.add_argument("--env-kwargs", type=json_object, default={})
    parser.add_argument("--reward", choices=REWARD_VARIANTS, default="default")
    parser.add_argument(
        "--kb",
        type=existing_dir,
        required=True,
        help="an offline knowledge base (see `simknot kb`)",
    )
    parser.add_argument("--method", choices=METHODS, default="simknot")
    parser.add_argument(
        "--mappings",
        type=existing_file,
        help="apgt only: the state mappings file (default: the packaged one, "
        "workers/core/envs/mappings.yaml)",
    )
    parser.add_argument(
        "--budget",
        type=_budget,
        default="cpu",
        help='smoke | cpu | paper, or JSON like \'{"profile": "cpu", "total_steps": 30000}\'',
    )
    add_transfer_mode_argument(parser)
    parser.add_argument("--seeds", type=seed_list, default=[0])
    parser.add_argument("--out", type=Path, required=True, help="the run folder to create")
    parser.add_argument("--no-progress", action="store_true")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``simknot transfer``."""
    import torch

    from contract.budgets import with_transfer_mode
    from workers.core.envs import TaskSpecError, describe_env, make_env
    from workers.core.envs.rewards import env_family
    from workers.core.knowledge import KnowledgeBase
    from workers.core.nn.device import resolve_device
    from workers.core.run_info import write_run_record
    from workers.core.sac.outputs import write_curve, write_seed_artifacts
    from workers.core.transfer import TransferHooks, TransferRequest, budget_for, run_transfer

    torch.set_num_threads(1)
    try:
        task = TaskSpec(args.target_env, args.env_kwargs, args.reward)
        env = make_env(task)
        chosen = with_transfer_mode(args.budget, args.transfer_mode) or args.budget
        budget = budget_for(chosen, env_family(env))
        env_info = describe_env(env)
        env.close()
        resolve_device(budget.device)
        mappings = _mappings(args)
    except (TaskSpecError, ValueError, TypeError) as exc:
        raise CliError(str(exc)) from exc
    entries = KnowledgeBase(args.kb).entries()
    out = new_run_folder(args.out)
    write_run_record(
        out,
        kind="transfer",
        task=task.to_dict(),
        method=args.method,
        budget=budget.to_dict(),
        seeds=args.seeds,
        kb=str(args.kb),
        entries=[e.id for e in entries],
        env=env_info.to_dict(),
    )
    if mappings is not None:
        return _run_apgt(args, task, budget, entries, mappings, out)

    bar = None if args.no_progress else PhaseProgressBar(args.method, budget.total_steps)
    result = run_transfer(
        TransferRequest(task, entries, args.method, budget, args.seeds),
        TransferHooks(callback=None if bar is None else bar.on_event),
    )
    if bar is not None:
        bar.close()
    summary = result.summary()
    if (summary["skill_check"] or {}).get("warning") is not None:
        print(f"warning: {summary['skill_check']['warning']}", file=sys.stderr)
    for seed, row in zip(args.seeds, result.similarity, strict=False):
        for entry_id, pair in row.items():
            pair.alignment.save(out / "alignments" / f"seed_{seed}" / entry_id)
    (out / "similarity.json").write_text(
        json.dumps(
            {str(seed): row for seed, row in zip(args.seeds, summary["similarity"], strict=False)},
            indent=2,
        )
    )
    write_curve(result.trainer, out)
    write_seed_artifacts(result.trainer, out)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    result.trainer.close()
    returns = summary["curve"]["mean_returns"]
    printed = {"out": str(out), **{key: summary[key] for key in PRINTED_KEYS}}
    print(json.dumps({**printed, "final_mean_returns": returns[-1] if returns else None}))
    return 0


def _mappings(args: argparse.Namespace) -> Any:
    """APGT's state mappings (``None`` for the other methods; ``--mappings`` only with apgt)."""
    from workers.core.apgt import Mappings

    if args.method != "apgt":
        if args.mappings is not None:
            raise ValueError("--mappings: only apgt reads state mappings")
        return None
    return Mappings.load() if args.mappings is None else Mappings.load(args.mappings)


def _run_apgt(
    args: argparse.Namespace, task: TaskSpec, budget: Any, entries: list[Any], mappings: Any,
    out: Path,
) -> int:  # fmt: skip
    """``--method apgt``: PPO with the nearest source critic's advantages; its outputs.

    The run folder has what ``simknot kb add --run`` reads: APGT's own runs become entries.
    """
    from workers.core.apgt import run_apgt
    from workers.core.sac.outputs import write_curve, write_seed_artifacts

    bar = None if args.no_progress else PhaseProgressBar("apgt", budget.total_steps)
    result = run_apgt(
        task, entries, budget, args.seeds, mappings=mappings,
        callback=None if bar is None else bar.on_event,
    )  # fmt: skip
    if bar is not None:
        bar.close()
    summary = result.summary()
    returns = result.trainer.curve.mean_returns()
    summary["final_return"] = {
        str(seed): float(returns[-1, i]) if len(returns) else None
        for i, seed in enumerate(args.seeds)
    }
    write_curve(result.trainer, out)
    write_seed_artifacts(result.trainer, out)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    result.trainer.close()
    printed = {k: summary[k] for k in ("method", "seeds", "sources", "skipped", "chosen_entry")}
    last = summary["curve"]["mean_returns"]
    print(
        json.dumps({"out": str(out), **printed, "final_mean_returns": last[-1] if last else None})
    )
    return 0
