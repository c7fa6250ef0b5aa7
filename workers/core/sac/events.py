"""What training reports as it goes: the workers forward these to the service."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from workers.core.stopping import StopCheck as StopCheck  # re-exported: the old home


class EvaluationEvent(NamedTuple):
    """One point of the learning curve: deterministic episodes at env step ``step``."""

    step: int
    returns: NDArray[np.float64]
    """Episode returns, ``(S, eval_episodes)``."""
    lengths: NDArray[np.int64]
    """Episode lengths, ``(S, eval_episodes)``."""


class EpisodeEvent(NamedTuple):
    """A training episode of seed ``seed`` ended at env step ``step``."""

    seed_index: int
    seed: int
    step: int
    episode_return: float
    length: int


class ProgressEvent(NamedTuple):
    """Periodic progress: ``done`` of ``total`` units of the current ``phase``."""

    phase: str
    done: int
    total: int


TrainingEvent = EvaluationEvent | EpisodeEvent | ProgressEvent
Callback = Callable[[TrainingEvent], None]
BehaviourPolicy = Callable[[NDArray[np.float32]], NDArray[np.floating]]
"""Maps the seeds' observations ``(S, obs_dim)`` to actions ``(S, act_dim)`` in env units;
row i belongs to seed i. Used instead of the agent's own actor (Algorithm 2)."""


@runtime_checkable
class SharedActing(Protocol):
    """A behaviour that acts for some seeds at some steps, the agent for the rest.

    Guided roll-in (JSRL, Uchendu et al. 2023): a guide acts the first steps of each episode
    and the agent's own stochastic policy the rest.
    """

    def act_some(
        self, obs: NDArray[np.float32], episode_steps: NDArray[np.int64]
    ) -> tuple[NDArray[np.floating], NDArray[np.bool_]]:
        """``(actions (S, act_dim) in env units, acting (S,))`` for the seeds' observations.

        ``episode_steps``: each seed's steps so far in its running episode. Rows whose
        ``acting`` is false are ignored: the agent acts there.
        """
        ...
