"""Checkpoints of a :class:`~workers.core.sac.trainer.SACTrainer`: tensors plus JSON, no pickles.

A checkpoint is a folder of two files:

``tensors.pt`` (``torch.save`` of tensors and lists of tensors, loaded with
``weights_only=True``):
    * ``agent``: actor, critics, target critics, log-temperature, and the three Adam
      optimisers' moments and step counts;
    * ``buffer``: every filled replay row of every seed, and the ring position;
    * ``update_randomness``: each seed's torch generator state, the drawn pools and position;
    * ``obs``: the current observation of each seed's env.

``state.json``:
    * task, seeds and SAC config;
    * step, update and evaluation counters, the learning curve and training episodes so far;
    * the running episode's return and length per seed;
    * numpy RNG states (action noise, action spaces) and each env's state
      (:func:`~workers.core.envs.capture_env_state`: physics, TimeLimit counter, env RNG).

Both files are written to temporary names and renamed, ``state.json`` last, so a crash while
saving leaves the previous checkpoint readable.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from workers.core.envs import TaskSpec, capture_env_state, restore_env_state
from workers.core.sac.config import SACConfig

if TYPE_CHECKING:
    from workers.core.sac.trainer import SACTrainer

FORMAT_VERSION = 1


def _write_atomically(path: Path, write: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def save_checkpoint(trainer: SACTrainer, directory: Path) -> Path:
    """Write ``trainer``'s checkpoint into ``directory`` (created if needed)."""
    directory.mkdir(parents=True, exist_ok=True)
    tensors = {
        "num_steps": trainer.num_steps,
        "agent": trainer.agent.state_dict(),
        "buffer": trainer.buffer.state_dict(),
        "update_randomness": trainer.update_randomness.state_dict(),
        "obs": torch.from_numpy(trainer.obs.copy()),
    }
    state = {
        "format": FORMAT_VERSION,
        "task": trainer.task.to_dict(),
        "seeds": trainer.seeds,
        "config": trainer.config.to_dict(),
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
    _write_atomically(directory / "tensors.pt", lambda p: torch.save(tensors, p))
    _write_atomically(directory / "state.json", lambda p: p.write_text(json.dumps(state)))
    return directory


def load_checkpoint(directory: Path) -> SACTrainer:
    """Rebuild the trainer saved in ``directory``."""
    from workers.core.sac.trainer import LearningCurve, SACTrainer

    state_path, tensors_path = directory / "state.json", directory / "tensors.pt"
    if not state_path.exists() or not tensors_path.exists():
        raise FileNotFoundError(f"{directory} holds no checkpoint (state.json, tensors.pt)")
    state = json.loads(state_path.read_text())
    if state.get("format") != FORMAT_VERSION:
        raise ValueError(f"{directory}: unknown checkpoint format {state.get('format')!r}")
    tensors = torch.load(tensors_path, weights_only=True)
    if tensors["num_steps"] != state["num_steps"]:
        raise ValueError(f"{directory}: tensors.pt and state.json are from different steps")

    trainer = SACTrainer(
        TaskSpec(**state["task"]), state["seeds"], SACConfig.from_dict(state["config"])
    )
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
    for rng, rng_state in zip(trainer.action_rngs, state["action_rngs"], strict=True):
        rng.bit_generator.state = rng_state
    for env, rng_state, env_state in zip(
        trainer.envs, state["action_space_rngs"], state["envs"], strict=True
    ):
        env.action_space.np_random.bit_generator.state = rng_state
        restore_env_state(env, env_state)
    return trainer
