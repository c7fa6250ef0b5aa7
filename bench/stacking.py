"""Benchmark: what stacking more seeds into one SAC costs, and whether it changes a seed's run.

Issue #16 names "stacked seeds in one batched trainer" as a way to train a step's transfer run
and its scratch baseline together. Whether that can keep "the same curves for the same seeds"
depends on whether a seed's numbers are the same when other members are stacked beside it,
and whether it pays depends on what a wider stack costs. For each stack (the seeds
``0..S-1``) this trains SAC (Table A.3, one torch thread, no evaluations) for ``--steps`` env
steps on ``--env`` and reports:

* seconds per env step of the whole stack, and per seed;
* for every stack that holds seed 0, whether seed 0's actor is bit-for-bit the actor of the
  reference stack's seed 0 (``--reference``, by default the first stack) after training.

With ``--grouped``, every stack of a multiple of the reference's size trains once more as
groups of that size (``SACTrainer``'s ``groups``: Adam's kernel gets each group's slices as
tensors of their own), the way a step's transfer run and its baseline could share one trainer.

Prints one JSON document. ``python -m bench.stacking [--env Hopper-v5] [--steps 2500]
[--stacks 1,3,6] [--grouped]``
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import torch

from workers.core.envs import TaskSpec
from workers.core.run_info import package_versions
from workers.core.sac.config import SACConfig
from workers.core.sac.trainer import SACTrainer


def train_stack(
    env_id: str, n_seeds: int, steps: int, learning_starts: int, groups: int = 1
) -> dict[str, Any]:
    """Train ``n_seeds`` stacked seeds (in ``groups``) for ``steps`` env steps: time, actors."""
    config = SACConfig(learning_starts=learning_starts, eval_every=0)
    trainer = SACTrainer(TaskSpec(env_id), list(range(n_seeds)), config, groups)
    try:
        started = time.perf_counter()
        trainer.train(steps)
        seconds = time.perf_counter() - started
        actor = [p.detach().clone() for p in trainer.agent.actor]
    finally:
        trainer.close()
    return {"seconds": seconds, "actor": actor}


def compare_stacks(
    env_id: str,
    stacks: list[int],
    steps: int,
    learning_starts: int,
    reference: int,
    grouped: bool = False,
) -> dict[str, Any]:
    """The report (see the module docstring)."""
    shapes = [(n, 1) for n in stacks]
    if grouped:
        shapes += [(n, n // reference) for n in stacks if n > reference and n % reference == 0]
    runs = {(n, g): train_stack(env_id, n, steps, learning_starts, g) for n, g in shapes}
    base = runs[(reference, 1)]["actor"]
    rows = []
    for (n, groups), run in runs.items():
        pairs = zip(run["actor"], base, strict=True)
        same = all(torch.equal(mine[:1], theirs[:1]) for mine, theirs in pairs)
        rows.append({
            "seeds": n,
            "groups": groups,
            "ms_per_env_step": round(1000 * run["seconds"] / steps, 3),
            "ms_per_env_step_per_seed": round(1000 * run["seconds"] / steps / n, 3),
            "cost_against_reference": round(run["seconds"] / runs[(reference, 1)]["seconds"], 3),
            "seed0_same_as_reference": same,
        })  # fmt: skip
    return {
        "env": env_id, "steps": steps, "learning_starts": learning_starts,
        "reference_stack": reference, "grouped": grouped, "threads": torch.get_num_threads(),
        "stacks": rows,
        "versions": package_versions(("torch", "numpy", "gymnasium", "mujoco")),
    }  # fmt: skip


def main() -> None:
    """Parse the arguments, measure, print the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--steps", type=int, default=2500)
    parser.add_argument("--learning-starts", type=int, default=500)
    parser.add_argument("--stacks", default="1,3,6", help="comma-separated stack sizes")
    parser.add_argument("--reference", type=int, default=None, help="default: the first stack")
    parser.add_argument(
        "--grouped", action="store_true", help="also train multiples of the reference in groups"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    stacks = [int(n) for n in args.stacks.split(",")]
    reference = stacks[0] if args.reference is None else args.reference
    if reference not in stacks:
        parser.error(f"--reference {reference} is not one of --stacks")
    report = compare_stacks(
        args.env, stacks, args.steps, args.learning_starts, reference, args.grouped
    )
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
