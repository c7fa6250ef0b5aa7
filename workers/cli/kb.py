"""``simknot kb``: build and inspect an offline knowledge base."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from workers.cli.arguments import existing_dir, positive
from workers.cli.errors import CliError


def add_parser(commands: Any) -> None:
    """Register ``simknot kb add`` and ``simknot kb list``."""
    kb = commands.add_parser("kb", help="build and list an offline knowledge base")
    actions = kb.add_subparsers(
        dest="kb_command", required=True, metavar="ACTION", parser_class=type(kb)
    )
    add = actions.add_parser(
        "add",
        help="consolidate one seed of a `simknot train` run into a knowledge base",
        description="Store a trained seed's policy and dataset as a knowledge-base entry, "
        "with its neighbour index and reward/transition models (Table A.1).",
    )
    add.add_argument("--kb", type=Path, required=True, help="the knowledge base folder")
    add.add_argument("--run", type=existing_dir, required=True, help="a `simknot train` run")
    add.add_argument("--seed", type=int, default=None, help="which seed (default: the first)")
    add.add_argument("--model-epochs", type=positive, default=300)
    add.add_argument(
        "--max-transitions",
        type=positive,
        default=None,
        help="keep at most this many transitions, a reward-stratified subsample "
        "(default 200,000: docs/simknot-core.md)",
    )
    add.set_defaults(handler=run_add)
    listing = actions.add_parser("list", help="list a knowledge base's entries as JSON")
    listing.add_argument("--kb", type=existing_dir, required=True)
    listing.set_defaults(handler=run_list)


def run_add(args: argparse.Namespace) -> int:
    """Execute ``simknot kb add``."""
    import numpy as np
    import torch

    from workers.core.dataset import Dataset
    from workers.core.envs import TaskSpec
    from workers.core.envs.factory import EnvInfo, SpaceInfo
    from workers.core.knowledge import KnowledgeBase
    from workers.core.knowledge.subsample import MAX_TRANSITIONS
    from workers.core.models import ModelConfig
    from workers.core.policies import load_policy
    from workers.core.sac.outputs import STATE_VALUES

    torch.set_num_threads(1)
    try:
        run = json.loads((args.run / "run.json").read_text())
        summary = json.loads((args.run / "summary.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CliError(f"--run: not a finished `simknot train` run ({exc})") from exc
    seed = run["seeds"][0] if args.seed is None else args.seed
    if seed not in run["seeds"]:
        raise CliError(f"--seed: the run has seeds {run['seeds']}, not {seed}")
    seed_dir = args.run / f"seed_{seed}"
    values_path = seed_dir / STATE_VALUES  # runs from before critics have none
    env = run["env"]

    def space(values: dict[str, Any]) -> SpaceInfo:
        inf = float("inf")
        low = (
            None
            if values["low"] is None
            else tuple(-inf if v is None else v for v in values["low"])
        )
        high = (
            None
            if values["high"] is None
            else tuple(inf if v is None else v for v in values["high"])
        )
        return SpaceInfo(values["kind"], tuple(values["shape"]), values["n"], low, high)

    entry = KnowledgeBase(args.kb).add(
        Dataset.load(seed_dir / "dataset.npz"),
        load_policy(seed_dir),
        TaskSpec(**run["task"]),
        EnvInfo(
            space(env["observation_space"]), space(env["action_space"]), env["max_episode_steps"]
        ),
        summary["final_return"][str(seed)],
        ModelConfig(epochs=args.model_epochs),
        extra={"source_run": str(args.run), "seed": seed},
        max_transitions=args.max_transitions or MAX_TRANSITIONS,
        state_values=np.load(values_path) if values_path.exists() else None,
        source_agent=_source_agent(args.run, seed_dir, run["seeds"].index(seed)),
    )
    print(json.dumps({"kb": str(args.kb), "entry_id": entry.id, **entry.meta}))
    return 0


def _source_agent(run_dir: Path, seed_dir: Path, seed_index: int) -> Any:
    """The seed's Q critics: its own files, else the run's final checkpoint, else none.

    Runs made before seed folders kept ``q_critics.*`` still have them in ``checkpoint/``
    (``simknot train`` saves one when it ends); a PPO run has neither.
    """
    from workers.core.sac.source_agent import SourceAgent, from_checkpoint

    if SourceAgent.exists(seed_dir):
        return SourceAgent.load(seed_dir)
    checkpoint = run_dir / "checkpoint"
    if (checkpoint / "tensors.pt").exists() and (checkpoint / "state.json").exists():
        return from_checkpoint(checkpoint, seed_index)
    return None


def run_list(args: argparse.Namespace) -> int:
    """Execute ``simknot kb list``."""
    from workers.core.knowledge import KnowledgeBase

    entries = [
        {
            k: e.meta.get(k)
            for k in (
                "id",
                "task",
                "n_transitions",
                "n_stored",
                "final_return",
                "critic",
                "created_at",
            )
        }
        for e in KnowledgeBase(args.kb).entries()
    ]
    print(json.dumps({"kb": str(args.kb), "entries": entries}))
    return 0
