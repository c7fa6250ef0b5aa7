"""Checkpoints of a :class:`~workers.core.sac.trainer.SACTrainer`: tensors plus JSON, no pickles.

The trainer saves and loads through here; this module knows the trainer only as the state it
reads and restores (:class:`CheckpointedTrainer`), so it imports nothing of the trainer.

A checkpoint is a folder of two files:

``tensors.pt`` (``torch.save`` of tensors and lists of tensors, loaded with
``weights_only=True``):
    * ``agent``: actor, critics, target critics, log-temperature, and the three Adam
      optimisers' moments and step counts;
    * ``buffer``: every filled replay row of every seed, and the ring position;
    * ``update_randomness``: each seed's torch generator state, the drawn pools and position;
    * ``obs``: the current observation of each seed's env.

``state.json``:
    * task, seeds, SAC config and the seeds' groups (``SACAgent``'s ``groups``);
    * step, update and evaluation counters, the learning curve and training episodes so far;
    * the running episode's return and length per seed;
    * numpy RNG states (action noise, action spaces) and each env's state
      (:func:`~workers.core.envs.capture_env_state`: physics, TimeLimit counter, env RNG).

Both files are written to temporary names and renamed, ``state.json`` last, so a crash while
saving leaves the previous checkpoint readable. :func:`read_checkpoint` checks both files and
says which trainer to build (task, seeds, config, groups); :meth:`Checkpoint.restore` then puts the
saved state into it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch
from numpy.typing import NDArray

from workers.core.envs import TaskSpec, capture_env_state, restore_env_state
from workers.core.sac.agent import SACAgent
from workers.core.sac.buffer import BatchedReplayBuffer
from workers.core.sac.config import SACConfig
from workers.core.sac.curve import LearningCurve
from workers.core.sac.randomness import UpdateRandomness

FORMAT_VERSION = 1


class CheckpointedTrainer(Protocol):
    """The state of a trainer that a checkpoint holds (what :class:`SACTrainer` has)."""

    @property
    def task(self) -> TaskSpec:
        """Saved: the restored trainer is built on it."""

    @property
    def seeds(self) -> list[int]:
        """Saved: the restored trainer is built with them."""

    @property
    def config(self) -> SACConfig:
        """Saved: the restored trainer is built with it."""

    @property
    def agent(self) -> SACAgent:
        """Networks, temperatures and optimiser moments (``tensors.pt``)."""

    @property
    def buffer(self) -> BatchedReplayBuffer:
        """Every filled replay row (``tensors.pt``)."""

    @property
    def update_randomness(self) -> UpdateRandomness:
        """Generator states and drawn pools of the updates (``tensors.pt``)."""

    @property
    def action_rngs(self) -> list[np.random.Generator]:
        """Action noise per seed (their states go to ``state.json``)."""

    @property
    def envs(self) -> list[gym.Env[Any, Any]]:
        """The training envs (their states go to ``state.json``)."""

    obs: NDArray[np.float32]
    num_steps: int
    num_updates: int
    num_evaluations: int
    episode_returns: NDArray[np.float64]
    episode_lengths: NDArray[np.int64]
    curve: LearningCurve
    episodes: list[list[tuple[int, float, int]]]


def _write_atomically(path: Path, write: Callable[[Path], object]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def _tensors_of(trainer: CheckpointedTrainer) -> dict[str, Any]:
    return {
        "num_steps": trainer.num_steps,
        "agent": trainer.agent.state_dict(),
        "buffer": trainer.buffer.state_dict(),
        "update_randomness": trainer.update_randomness.state_dict(),
        "obs": torch.from_numpy(trainer.obs.copy()),
    }


def _state_of(trainer: CheckpointedTrainer) -> dict[str, Any]:
    return {
        "format": FORMAT_VERSION,
        "task": trainer.task.to_dict(),
        "seeds": trainer.seeds,
        "config": trainer.config.to_dict(),
        "groups": trainer.agent.groups,
        "num_steps": trainer.num_steps,
        "num_updates": trainer.num_updates,
        "num_evaluations": trainer.num_evaluations,
        "episode_returns": trainer.episode_returns.tolist(),
        "episode_lengths": trainer.episode_lengths.tolist(),
        "curve": {
            "steps": trainer.curve.steps,
            "returns": [r.tolist() for r in trainer.curve.returns],
        },
        "episodes": trainer.episodes,
        "action_rngs": [rng.bit_generator.state for rng in trainer.action_rngs],
        "action_space_rngs": [
            env.action_space.np_random.bit_generator.state for env in trainer.envs
        ],
        "envs": [capture_env_state(env) for env in trainer.envs],
    }


def write_checkpoint(trainer: CheckpointedTrainer, directory: Path) -> Path:
    """Write ``trainer``'s checkpoint into ``directory`` (created if needed); the folder."""
    directory.mkdir(parents=True, exist_ok=True)
    tensors, state = _tensors_of(trainer), _state_of(trainer)
    _write_atomically(directory / "tensors.pt", lambda p: torch.save(tensors, p))
    _write_atomically(directory / "state.json", lambda p: p.write_text(json.dumps(state)))
    return directory


@dataclass(frozen=True)
class Checkpoint:
    """A checkpoint read back: which trainer to build, and the state to restore into it."""

    task: TaskSpec
    seeds: list[int]
    config: SACConfig
    groups: int
    """``SACAgent``'s ``groups`` (1 in checkpoints from before it was saved)."""
    state: dict[str, Any]
    """``state.json``."""
    tensors: dict[str, Any]
    """``tensors.pt``."""

    def restore(self, trainer: CheckpointedTrainer) -> None:
        """Put the saved state into a trainer just built from this checkpoint's fields."""
        state, tensors = self.state, self.tensors
        trainer.agent.load_state_dict(tensors["agent"])
        trainer.buffer.load_state_dict(tensors["buffer"])
        trainer.update_randomness.load_state_dict(tensors["update_randomness"])
        trainer.obs = tensors["obs"].numpy().copy()
        trainer.num_steps = state["num_steps"]
        trainer.num_updates = state["num_updates"]
        trainer.num_evaluations = state["num_evaluations"]
        trainer.episode_returns = np.asarray(state["episode_returns"], dtype=np.float64)
        trainer.episode_lengths = np.asarray(state["episode_lengths"], dtype=np.int64)
        trainer.curve = LearningCurve(
            steps=list(state["curve"]["steps"]),
            returns=[np.asarray(r, dtype=np.float64) for r in state["curve"]["returns"]],
        )
        trainer.episodes = [
            [(int(s), float(r), int(n)) for s, r, n in seed_episodes]
            for seed_episodes in state["episodes"]
        ]
        self._restore_randomness_and_envs(trainer)

    def _restore_randomness_and_envs(self, trainer: CheckpointedTrainer) -> None:
        state = self.state
        for rng, rng_state in zip(trainer.action_rngs, state["action_rngs"], strict=True):
            rng.bit_generator.state = rng_state
        for env, rng_state, env_state in zip(
            trainer.envs, state["action_space_rngs"], state["envs"], strict=True
        ):
            env.action_space.np_random.bit_generator.state = rng_state
            restore_env_state(env, env_state)


def read_checkpoint(directory: Path) -> Checkpoint:
    """Read and check the checkpoint saved in ``directory``.

    Raises:
        FileNotFoundError: ``directory`` holds no checkpoint.
        ValueError: an unknown format, or files from different steps.
    """
    state_path, tensors_path = directory / "state.json", directory / "tensors.pt"
    if not state_path.exists() or not tensors_path.exists():
        raise FileNotFoundError(f"{directory} holds no checkpoint (state.json, tensors.pt)")
    state = json.loads(state_path.read_text())
    if state.get("format") != FORMAT_VERSION:
        raise ValueError(f"{directory}: unknown checkpoint format {state.get('format')!r}")
    tensors = torch.load(tensors_path, weights_only=True)
    if tensors["num_steps"] != state["num_steps"]:
        raise ValueError(f"{directory}: tensors.pt and state.json are from different steps")
    return Checkpoint(
        TaskSpec(**state["task"]),
        list(state["seeds"]),
        SACConfig.from_dict(state["config"]),
        int(state.get("groups", 1)),
        state,
        tensors,
    )
