"""The SAC hooks SimKnoT needs, used from plain Python (no server).

1. Train a "source" agent on InvertedPendulum and keep its policy.
2. Train a "target" agent: a sampling period with its own actor, then a transfer period
   acting with the source policy (every transition still lands in its buffer and it keeps
   updating: Algorithm 2), then fixed-buffer optimisation (Algorithm 1, lines 13-15), then
   plain SAC to the end of the budget.
3. Save the target's dataset and a checkpoint, resume from it, and print the curve.

Run: ``python examples/transfer_hooks.py --steps 2000`` (each phase is a fraction of it).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import torch

from workers.core.envs import TaskSpec
from workers.core.sac import SACConfig, SACTrainer


def main() -> None:
    """Run the three parts and print a JSON summary."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=4000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    task = TaskSpec("InvertedPendulum-v5", reward="dense")
    config = SACConfig(eval_every=max(args.steps // 8, 1), eval_episodes=3)

    source = SACTrainer(task, seeds=[100], config=config)
    source.train(args.steps)
    source_policy = source.policy(0)

    target = SACTrainer(task, seeds=[0, 1], config=config)
    target.train(args.steps // 4, phase="sampling")
    target.train(args.steps // 4, behaviour=source_policy.act, phase="transfer")
    target.optimize_fixed_buffer(args.steps // 4)
    with tempfile.TemporaryDirectory() as tmp:
        target.dataset(0).save(Path(tmp) / "dataset.npz")
        target.save_checkpoint(Path(tmp) / "checkpoint")
        resumed = SACTrainer.load_checkpoint(Path(tmp) / "checkpoint")
    resumed.train(args.steps - resumed.num_steps, phase="training")

    print(
        json.dumps(
            {
                "source_final_return": float(source.curve.mean_returns()[-1, 0]),
                "target_curve_steps": resumed.curve.steps,
                "target_mean_returns": np.round(
                    resumed.curve.mean_returns().mean(axis=1), 1
                ).tolist(),
                "target_updates": resumed.num_updates,
            }
        )
    )


if __name__ == "__main__":
    main()
