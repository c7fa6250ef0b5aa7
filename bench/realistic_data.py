"""Datasets written by real SAC runs, cached on disk, for the alignment benchmarks.

``source_and_targets(work, env_id, ...)`` trains one source run (``source_steps``, seed 1000)
and one target run per seed (``target_steps``): the target's first ``n`` rows are what an
``n``-step sampling period (Algorithm 1, lines 2-5) of that seed would have collected.
Each run is written once to ``work/<name>.npz`` and reused.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from workers.core.dataset import Dataset
from workers.core.envs import TaskSpec, probe_task
from workers.core.sac import SACConfig, SACTrainer

SOURCE_SEED = 1000


def sac_dataset(work: Path, name: str, task: TaskSpec, steps: int, seed: int) -> Dataset:
    """The transitions of a ``steps``-step SAC run of ``task`` (cached as ``work/name.npz``)."""
    path = work / f"{name}.npz"
    if path.exists():
        return Dataset.load(path)
    trainer = SACTrainer(task, [seed], SACConfig(eval_every=0))
    trainer.train(steps)
    dataset = trainer.dataset(0)
    trainer.close()
    work.mkdir(parents=True, exist_ok=True)
    dataset.save(path)
    return dataset


def source_and_targets(
    work: Path, task: TaskSpec, source_steps: int, target_steps: int, seeds: Sequence[int]
) -> tuple[Dataset, list[Dataset]]:
    """A source run and one target run per seed of ``task``."""
    label = task.env_id.split("-")[0].lower() + ("" if task.reward == "default" else task.reward)
    source = sac_dataset(work, f"{label}-source-{source_steps}", task, source_steps, SOURCE_SEED)
    targets = [
        sac_dataset(work, f"{label}-target-{target_steps}-seed{s}", task, target_steps, s)
        for s in seeds
    ]
    return source, targets


def sampling_period(dataset: Dataset, task: TaskSpec, n: int) -> Dataset:
    """The first ``n`` rows, normalised with their own bounds (as an ``n``-step run would be)."""
    head = dataset.head(n)
    info = probe_task(task)
    plain = Dataset(
        head.obs, head.actions, head.rewards, head.next_obs, head.terminated, head.truncated
    )
    return plain.with_bounds(info.observation, info.action)
