"""Tables 4.2, 4.3 and 4.4 of the seed: Chapter 4's similarity and Q transfer on six tasks.

Protocol (seed Section 4.3):

1. Every task learns two Q tables from scratch, independently (the "twin" seeds). The first
   is the task as a *source*, the second as a *target*.
2. Table 4.2: ``Ī^S`` and ``Ī^A`` of every target against every source (the diagonal compares a
   task with its twin).
3. Table 4.3: each target's sources ranked by each score.
4. Table 4.4: for every target and every *other* source, the target's Q is initialised by
   Section 4.2's transfer (the mapping computed against the target's completely learned twin,
   as Section 4.3.1 says), then learns for the same number of episodes with the transfer
   schedules; its total reward is divided by that of learning from scratch on the same seeds
   (the transfer ratio of Section 2.4). Eq. 6.1's ``(TR - TR_scratch) / |TR_scratch|`` is
   reported too: with negative returns (Taxi, Acrobot, Mountain Car, Pendulum) a ratio of
   areas above 1 means *more* negative reward, so only Eq. 6.1's sign reads the same for
   every task.
5. A control the seed does not run: each target learns from a zero table with the *transfer*
   schedules (lr 0.5 → 0.01, ε 0.25 → 0.01). A transfer that beats scratch but not this
   control owes its gain to the schedules, not to the copied Q values.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workers.core.envs import TaskSpec
from workers.core.metrics import compare_to_scratch, total_reward
from workers.core.metrics.ratios import RatioReport
from workers.core.similarity.values import ValueSimilarity, value_similarity
from workers.core.stopping import StopCheck, StoppedError
from workers.core.tabular.qlearning import (
    QLearningConfig,
    QLearningResult,
    curve_of,
    learn_from_scratch,
    linear_schedule,
    make_learner,
)
from workers.core.transfer.qvalues import transfer_q_values

SEED_TASKS: dict[str, TaskSpec] = {
    "FL": TaskSpec("FrozenLake-v1"),
    "F8": TaskSpec("FrozenLake-v1", {"map_name": "8x8"}),
    "TA": TaskSpec("Taxi-v4"),  # Gymnasium 1.x registers Taxi-v4 only (v3 is deprecated)
    "AC": TaskSpec("Acrobot-v1", discretize="seed"),
    "MC": TaskSpec("MountainCar-v0", discretize="seed"),
    "PE": TaskSpec("Pendulum-v1", discretize="seed"),
}
"""The six tasks of Table 4.1, by the seed's acronyms."""


@dataclass
class ValueTables:
    """Everything the three tables hold, by task acronym."""

    names: list[str]
    config: QLearningConfig
    twin_seeds: tuple[int, int]
    transfer_seeds: tuple[int, ...]
    state_scores: dict[str, dict[str, float]] = field(default_factory=dict)
    """Target → source → ``Ī^S`` (Table 4.2, left)."""
    action_scores: dict[str, dict[str, float]] = field(default_factory=dict)
    """Target → source → ``Ī^A`` (Table 4.2, right)."""
    scratch_area: dict[str, float] = field(default_factory=dict)
    """Target → area under its scratch curve (mean over the transfer seeds)."""
    transfer_area: dict[str, dict[str, float]] = field(default_factory=dict)
    """Target → source → area under the curve after transferring from it."""
    final_returns: dict[str, list[float]] = field(default_factory=dict)
    """Task → the twins' final greedy returns (how well each table was learned)."""
    reports: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    """Target → source → SPEC §2's metrics against scratch (Eq. 6.1's ratio included)."""
    control_reports: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Target → the zero table with the transfer schedules, against scratch."""

    def ranking(self, target: str, score: str = "state") -> list[str]:
        """Table 4.3: the sources of ``target``, most similar first (ties: table order)."""
        scores = self.state_scores if score == "state" else self.action_scores
        row = scores[target]
        return sorted(row, key=lambda source: -row[source])

    def transfer_ratio(self, target: str, source: str) -> float | None:
        """Table 4.4: ``TR_transfer / TR_scratch`` (``None`` for a zero scratch area)."""
        scratch = self.scratch_area[target]
        if scratch == 0.0:
            return None
        return self.transfer_area[target][source] / scratch

    def eq_6_1(self, target: str, source: str) -> float | None:
        """Eq. 6.1 for the same pair, with the project's rule for small scratch areas."""
        ratio: float | None = self.reports[target][source]["total_reward_ratio"]
        return ratio

    def to_dict(self) -> dict[str, Any]:
        """JSON form, the derived tables included."""
        return {
            "names": self.names,
            "config": self.config.to_dict(),
            "twin_seeds": list(self.twin_seeds),
            "transfer_seeds": list(self.transfer_seeds),
            "state_scores": self.state_scores,
            "action_scores": self.action_scores,
            "rankings": {
                t: {"state": self.ranking(t, "state"), "action": self.ranking(t, "action")}
                for t in self.state_scores
            },
            "scratch_area": self.scratch_area,
            "transfer_area": self.transfer_area,
            "transfer_ratio": {
                t: {s: self.transfer_ratio(t, s) for s in row}
                for t, row in self.transfer_area.items()
            },
            "eq_6_1": {
                t: {s: self.eq_6_1(t, s) for s in row} for t, row in self.transfer_area.items()
            },
            "final_returns": self.final_returns,
            "reports": self.reports,
            "control_reports": self.control_reports,
        }


def _area(episodes: np.ndarray, curves: np.ndarray) -> float:
    return float(total_reward(episodes.tolist(), curves.mean(axis=0).tolist()))


def _transfer_run(
    task: TaskSpec,
    seeds: list[int],
    config: QLearningConfig,
    q_init: np.ndarray | None,
    scratch: QLearningResult,
    should_stop: StopCheck | None = None,
) -> RatioReport:
    """Learn from ``q_init`` with the transfer schedules; SPEC §2's metrics against scratch.

    Raises:
        StoppedError: ``should_stop`` said so.
    """
    learner = make_learner(task, seeds, config, q_init)
    try:
        completed = learner.train(
            linear_schedule(*config.transfer_learning_rate, config.episodes),
            linear_schedule(*config.transfer_epsilon, config.episodes),
            should_stop=should_stop,
        )
        if not completed:
            raise StoppedError("a transfer run was stopped")
        episodes, curves = curve_of(learner)
    finally:
        learner.close()
    return compare_to_scratch(
        episodes.tolist(),
        curves.mean(axis=0).tolist(),
        scratch.episodes.tolist(),
        scratch.curve.mean(axis=0).tolist(),
    )


def value_tables(
    tasks: Mapping[str, TaskSpec] | None = None,
    config: QLearningConfig | None = None,
    twin_seeds: tuple[int, int] = (0, 1),
    transfer_seeds: Sequence[int] = (2,),
    on_run: Callable[[str], None] | None = None,
    should_stop: StopCheck | None = None,
) -> ValueTables:
    """Run the protocol (see the module docstring); ``on_run(label)`` after each learning run.

    Runs: 1 twin pair per task, then per target 1 scratch run, 1 control run and 1 transfer
    run per other source, every run on ``transfer_seeds`` at once.

    Raises:
        StoppedError: ``should_stop`` (asked inside every run) said so.
    """

    def scratch_run(task: TaskSpec, run_seeds: list[int]) -> QLearningResult:
        learned = learn_from_scratch(task, run_seeds, config, should_stop=should_stop)
        if not learned.completed:
            raise StoppedError("a scratch run was stopped")
        return learned

    tasks = dict(tasks or SEED_TASKS)
    config = config or QLearningConfig()
    names = list(tasks)
    result = ValueTables(names, config, twin_seeds, tuple(transfer_seeds))
    twins: dict[str, np.ndarray] = {}
    for name in names:
        learned = scratch_run(tasks[name], list(twin_seeds))
        twins[name] = learned.q
        result.final_returns[name] = learned.curve[:, -1].tolist()
        if on_run is not None:
            on_run(f"{name} twins")
    similarity: dict[str, dict[str, ValueSimilarity]] = {}
    for target in names:
        similarity[target] = {s: value_similarity(twins[s][0], twins[target][1]) for s in names}
        result.state_scores[target] = {s: v.state_score for s, v in similarity[target].items()}
        result.action_scores[target] = {s: v.action_score for s, v in similarity[target].items()}
    seeds = list(transfer_seeds)
    for target in names:
        scratch = scratch_run(tasks[target], seeds)
        result.scratch_area[target] = _area(scratch.episodes, scratch.curve)
        if on_run is not None:
            on_run(f"{target} scratch")
        result.transfer_area[target] = {}
        result.reports[target] = {}

        control = _transfer_run(tasks[target], seeds, config, None, scratch, should_stop)
        result.control_reports[target] = control.to_dict()
        if on_run is not None:
            on_run(f"{target} control")
        for source in names:
            if source == target:
                continue
            q_init = transfer_q_values(twins[source][0], similarity[target][source])
            report = _transfer_run(tasks[target], seeds, config, q_init, scratch, should_stop)
            result.transfer_area[target][source] = report.total_reward
            result.reports[target][source] = report.to_dict()
            if on_run is not None:
                on_run(f"{source} -> {target}")
    return result


def runs_in(names: Sequence[str]) -> int:
    """How many learning runs :func:`value_tables` makes for these tasks."""
    n = len(names)
    return n + 2 * n + n * (n - 1)
