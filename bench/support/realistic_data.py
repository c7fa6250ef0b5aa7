"""Datasets written by real SAC runs, cached on disk, for the alignment benchmarks.

``source_and_targets(work, env_id, ...)`` trains one source run (``source_steps``, seed 1000)
and one target run per seed (``target_steps``): the target's first ``n`` rows are what an
``n``-step sampling period (Algorithm 1, lines 2-5) of that seed would have collected.
Each run is written once to ``work/<name>.npz`` and reused.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from workers.core.dataset import Dataset
from workers.core.envs import TaskSpec, probe_task
from workers.core.envs.factory import make_env
from workers.core.sac import SACConfig, SACTrainer
from workers.core.sac.policy import GaussianPolicy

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


def policy_rollouts(
    work: Path, task: TaskSpec, policy_steps: int, rows: int, seed: int = SOURCE_SEED
) -> Dataset:
    """``rows`` transitions of a trained SAC policy with exploration noise (cached).

    The policy is seed ``seed``'s after a ``policy_steps``-step SAC run (the run's own replay
    data is the first ``policy_steps`` rows). The rest are rollouts of that policy in 16
    environments at once, each episode with its own Gaussian action noise, σ drawn from
    [0.05, 0.5] of the half action range: real states of the task, spread around what a
    trained agent visits, as a long SAC run's replay buffer is.
    """
    label = task.env_id.split("-")[0].lower()
    path = work / f"{label}-rollouts-{policy_steps}-{rows}.npz"
    if path.exists():
        return Dataset.load(path)
    trainer = SACTrainer(task, [seed], SACConfig(eval_every=0))
    trainer.train(policy_steps)
    replay, policy = trainer.dataset(0), trainer.policy(0)
    trainer.close()
    parts = [replay, _noisy_rollouts(task, policy, rows - len(replay), seed)]
    data = Dataset(*(np.concatenate([getattr(p, f) for p in parts]) for f in _FIELDS))
    info = probe_task(task)
    data = data.with_bounds(info.observation, info.action)
    work.mkdir(parents=True, exist_ok=True)
    data.save(path)
    return data


_FIELDS = ("obs", "actions", "rewards", "next_obs", "terminated", "truncated")


def _noisy_rollouts(task: TaskSpec, policy: GaussianPolicy, rows: int, seed: int) -> Dataset:
    """``rows`` transitions of ``policy`` plus per-episode Gaussian noise, 16 envs in lockstep."""
    rng = np.random.default_rng(seed)
    envs = [make_env(task) for _ in range(16)]
    obs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(envs)])
    low, high = policy.config.action_low, policy.config.action_high
    half = (np.asarray(high) - np.asarray(low)) / 2
    sigma = rng.uniform(0.05, 0.5, (len(envs), 1)) * half
    columns: dict[str, list[np.ndarray]] = {f: [] for f in _FIELDS}
    for _ in range(-(-rows // len(envs))):
        actions = np.clip(
            policy.act(obs) + rng.normal(size=(len(envs), len(half))) * sigma, low, high
        )
        steps = [env.step(a) for env, a in zip(envs, actions, strict=True)]
        next_obs = np.stack([s[0] for s in steps])
        for name, value in zip(
            _FIELDS,
            (
                obs,
                actions,
                [s[1] for s in steps],
                next_obs,
                [s[2] for s in steps],
                [s[3] for s in steps],
            ),
            strict=True,
        ):
            columns[name].append(np.asarray(value))
        obs = next_obs.copy()
        for i, (_, _, terminated, truncated, _) in enumerate(steps):
            if terminated or truncated:
                obs[i] = envs[i].reset()[0]
                sigma[i] = rng.uniform(0.05, 0.5) * half
    for env in envs:
        env.close()
    # Interleaved by env step; reorder so each env's transitions are contiguous, like a buffer.
    stacked = {
        k: np.stack(v, axis=1).reshape(-1, *np.shape(v[0])[1:])[:rows] for k, v in columns.items()
    }
    return Dataset(
        stacked["obs"].astype(np.float32),
        stacked["actions"].astype(np.float32),
        stacked["rewards"].astype(np.float32),
        stacked["next_obs"].astype(np.float32),
        stacked["terminated"].astype(bool),
        stacked["truncated"].astype(bool),
    )
