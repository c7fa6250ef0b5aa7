"""Chapter 4's transfer for a discrete target, against the discrete entries of a knowledge base.

Per seed: learn from scratch for the budget's ``sampling_episodes`` (a partially learned Q,
Section 4.1), score it against every source Q table by the mean of ``I^S`` (or of ``I^A``),
copy the Q values of the most similar source (Section 4.2), and let Q-learning run its course
with the transfer schedules (lr 0.5 → 0.01, ε 0.25 → 0.01). With no source, the run just
continues from scratch, so it equals its scratch baseline on the same seed: both draw the same
random numbers up to the transfer.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from workers.core.envs import TaskSpec
from workers.core.similarity.values import ValueSimilarity, value_similarity
from workers.core.tabular.budget import TabularBudget
from workers.core.tabular.qlearning import CurvePoint, QLearner, linear_schedule, make_learner
from workers.core.transfer.qvalues import transfer_q_values

Score = Literal["state", "action"]
"""Which Chapter 4 score chooses the source: mean of ``I^S`` (default) or of ``I^A``."""


@dataclass(frozen=True)
class ValueSource:
    """A learned Q table a target may transfer from."""

    id: str
    q: np.ndarray


@dataclass(frozen=True)
class EpisodePhase:
    """One phase of a discrete run: training episodes ``[start, end)``."""

    name: str
    start_episode: int
    end_episode: int
    seconds: float


@dataclass
class ValueTransferResult:
    """A finished (or stopped) discrete transfer run."""

    learner: QLearner
    similarity: list[dict[str, ValueSimilarity]]
    """Per seed: source id → its similarity to the partially learned target."""
    chosen: list[str | None]
    """Per seed: the source transferred from (``None``: none, learned from scratch)."""
    phases: list[EpisodePhase] = field(default_factory=list)
    completed: bool = True

    @property
    def transferred(self) -> bool:
        """Whether any seed transferred."""
        return any(c is not None for c in self.chosen)


def choose_source(scores: dict[str, ValueSimilarity], score: Score = "state") -> str | None:
    """The most similar source (ties: the earliest), or ``None`` for no sources."""
    if not scores:
        return None

    def value(source_id: str) -> float:
        found = scores[source_id]
        return found.state_score if score == "state" else found.action_score

    return max(scores, key=value)


def run_value_transfer(
    task: TaskSpec,
    sources: Sequence[ValueSource],
    budget: TabularBudget,
    seeds: Sequence[int],
    score: Score = "state",
    on_eval: Callable[[CurvePoint], None] | None = None,
    on_phase: Callable[[str], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> ValueTransferResult:
    """Learn ``task`` with Chapter 4's similarity and transfer (see the module docstring).

    The caller owns ``result.learner`` (``close()`` it).
    """
    if score not in ("state", "action"):
        raise ValueError(f"score must be 'state' or 'action', not {score!r}")
    config = budget.q_learning()
    learner = make_learner(task, seeds, config)
    scratch_lr = linear_schedule(*config.learning_rate, config.episodes)
    scratch_eps = linear_schedule(*config.epsilon, config.episodes)
    result = ValueTransferResult(learner, [{} for _ in seeds], [None] * len(seeds))
    pre = budget.sampling_episodes if sources else 0

    def phase(name: str, start: int, end: int, began: float) -> None:
        result.phases.append(EpisodePhase(name, start, end, time.perf_counter() - began))

    if sources:
        if pre:
            began = time.perf_counter()
            if on_phase is not None:
                on_phase("sampling")
            if not learner.train(scratch_lr[:pre], scratch_eps[:pre], on_eval, should_stop):
                result.completed = False
                return result
            phase("sampling", 0, pre, began)
        began = time.perf_counter()
        if on_phase is not None:
            on_phase("similarity")
        for i in range(len(seeds)):
            result.similarity[i] = {s.id: value_similarity(s.q, learner.q[i]) for s in sources}
            result.chosen[i] = choose_source(result.similarity[i], score)
        phase("similarity", pre, pre, began)
        by_id = {s.id: s for s in sources}
        for i, chosen in enumerate(result.chosen):
            if chosen is not None:  # Section 4.2: Q'(s', a') <- Q(s, a) of the best pair
                learner.q[i] = transfer_q_values(by_id[chosen].q, result.similarity[i][chosen])
    began = time.perf_counter()
    if on_phase is not None:
        on_phase("training")
    rest = config.episodes - pre
    if result.transferred:
        # Seeds that transferred follow the transfer schedules; all seeds share them here
        # (with sources, every seed chooses one).
        lr = linear_schedule(*config.transfer_learning_rate, rest)
        eps = linear_schedule(*config.transfer_epsilon, rest)
    else:
        lr, eps = scratch_lr[pre:], scratch_eps[pre:]
    result.completed = learner.train(lr, eps, on_eval, should_stop)
    phase("training", pre, learner.episodes_done, began)
    return result
