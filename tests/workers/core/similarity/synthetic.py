"""A small synthetic continuous task for the similarity tests.

Uniform states in [0, 1]³, uniform actions in [-1, 1]², a step of 0.1 · action, and a reward
that depends on the next state and the action; ``seed`` draws an independent sample of the
same task (a twin), ``rewards_permutation`` destroys the reward's relation to the rest.
"""

import numpy as np

from workers.core.dataset import Dataset
from workers.core.envs.factory import SpaceInfo

N_ROWS = 2000
OBS_SPACE = SpaceInfo("box", (3,), low=(-np.inf,) * 3, high=(np.inf,) * 3)
ACTION_SPACE = SpaceInfo("box", (2,), low=(-1.0, -1.0), high=(1.0, 1.0))


def synthetic_task(seed: int = 0, rewards_permutation: np.ndarray | None = None) -> Dataset:
    """``N_ROWS`` transitions of the task, with normalisation bounds."""
    rng = np.random.default_rng(seed)
    obs = rng.random((N_ROWS, 3)).astype(np.float32)
    actions = rng.uniform(-1.0, 1.0, (N_ROWS, 2)).astype(np.float32)
    step = 0.1 * np.stack([actions[:, 0], actions[:, 1], actions[:, 0]], axis=1)
    next_obs = np.clip(obs + step, 0.0, 1.0).astype(np.float32)
    rewards = np.tanh(6.0 * (next_obs[:, 0] - 0.5)) - 0.2 * (actions**2).sum(axis=1)
    if rewards_permutation is not None:
        rewards = rewards[rewards_permutation]
    done = np.zeros(N_ROWS, dtype=bool)
    raw = Dataset(obs, actions, rewards.astype(np.float32), next_obs, done, done)
    return raw.with_bounds(OBS_SPACE, ACTION_SPACE)
