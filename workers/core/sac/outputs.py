"""Write a finished training's outputs into a run folder (SAC's, or PPO's for APGT).

Layout (one sub-folder per seed, the same files the knowledge base's artifacts hold)::

    curve.json          {"steps": [...], "seeds": [...], "mean_returns": [[per seed]...],
                         "returns": [[[per episode] per seed] per step]}
    curve.csv           step,seed,mean_return,std_return
    episodes.csv        seed,step,return,length   (every training episode)
    seed_<k>/dataset.npz   the whole replay data (workers.core.dataset format)
    seed_<k>/policy.pt     the actor's state_dict;  seed_<k>/policy.json  its config
    seed_<k>/state_values.npy  the policy's value of each dataset row's state (SAC:
                           E_{a~π}[min_j Q_j(s, a)]; PPO: its critic), which
                           ``simknot kb add`` distils into the entry's critic
    seed_<k>/q_critics.pt, q_critics.json  a SAC seed's twin Q critics and temperature
                           (workers.core.sac.source_agent), kept by ``simknot kb add``
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from workers.core.dataset import Dataset
from workers.core.sac.curve import LearningCurve
from workers.core.sac.source_agent import SourceAgent

STATE_VALUES = "state_values.npy"


class SavablePolicy(Protocol):
    """A policy that writes ``policy.pt`` / ``policy.json``."""

    def save(self, directory: str | Path) -> Path:
        """Write the policy's files into ``directory``."""
        ...


class TrainedSeeds(Protocol):
    """What a finished training of S seeds offers its outputs (SAC's and PPO's trainers)."""

    seeds: list[int]
    curve: LearningCurve
    episodes: list[list[tuple[int, float, int]]]

    def dataset(self, seed_index: int) -> Dataset:
        """The seed's transitions."""
        ...

    def policy(self, seed_index: int) -> SavablePolicy:
        """The seed's policy."""
        ...

    def policy_values(self, seed_index: int, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """The seed's value of its policy at raw observations."""
        ...


@runtime_checkable
class KeepsCritics(Protocol):
    """A trainer whose seeds have Q critics a warm start can continue from (SAC's)."""

    def source_agent(self, seed_index: int) -> SourceAgent:
        """The seed's twin critics and temperature."""
        ...


def write_curve(trainer: TrainedSeeds, directory: Path) -> None:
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


def write_seed_artifacts(trainer: TrainedSeeds, directory: Path) -> dict[int, dict[str, str]]:
    """Each seed's dataset and policy; returns their paths by seed."""
    paths: dict[int, dict[str, str]] = {}
    for index, seed in enumerate(trainer.seeds):
        seed_dir = directory / f"seed_{seed}"
        data = trainer.dataset(index)
        dataset = data.save(seed_dir / "dataset.npz")
        trainer.policy(index).save(seed_dir)
        values = trainer.policy_values(index, data.obs)
        np.save(seed_dir / STATE_VALUES, values, allow_pickle=False)
        if isinstance(trainer, KeepsCritics):
            trainer.source_agent(index).save(seed_dir)
        paths[seed] = {"dataset": str(dataset), "policy": str(seed_dir / "policy.pt")}
    return paths
