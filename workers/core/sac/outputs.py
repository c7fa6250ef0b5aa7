"""Write a finished SAC run's outputs into a run folder.

Layout (one sub-folder per seed, the same files the knowledge base's artifacts hold)::

    curve.json          {"steps": [...], "seeds": [...], "mean_returns": [[per seed]...],
                         "returns": [[[per episode] per seed] per step]}
    curve.csv           step,seed,mean_return,std_return
    episodes.csv        seed,step,return,length   (every training episode)
    seed_<k>/dataset.npz   the whole replay data (workers.core.dataset format)
    seed_<k>/policy.pt     the actor's state_dict;  seed_<k>/policy.json  its config
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from workers.core.sac.trainer import SACTrainer


def write_curve(trainer: SACTrainer, directory: Path) -> None:
    """``curve.json``, ``curve.csv`` and ``episodes.csv``."""
    curve = trainer.curve
    (directory / "curve.json").write_text(
        json.dumps(
            {
                "steps": curve.steps,
                "seeds": trainer.seeds,
                "mean_returns": curve.mean_returns().tolist(),
                "returns": [r.tolist() for r in curve.returns],
            }
        )
    )
    with (directory / "curve.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["step", "seed", "mean_return", "std_return"])
        for step, returns in zip(curve.steps, curve.returns, strict=True):
            for seed, row in zip(trainer.seeds, returns, strict=True):
                writer.writerow([step, seed, f"{row.mean():.6g}", f"{row.std():.6g}"])
    with (directory / "episodes.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["seed", "step", "return", "length"])
        for seed, episodes in zip(trainer.seeds, trainer.episodes, strict=True):
            for step, episode_return, length in episodes:
                writer.writerow([seed, step, f"{episode_return:.6g}", length])


def write_seed_artifacts(trainer: SACTrainer, directory: Path) -> dict[int, dict[str, str]]:
    """Each seed's dataset and policy; returns their paths by seed."""
    paths: dict[int, dict[str, str]] = {}
    for index, seed in enumerate(trainer.seeds):
        seed_dir = directory / f"seed_{seed}"
        dataset = trainer.dataset(index).save(seed_dir / "dataset.npz")
        trainer.policy(index).save(seed_dir)
        paths[seed] = {"dataset": str(dataset), "policy": str(seed_dir / "policy.pt")}
    return paths
