"""The lifelong loop of Chapter 6, offline: a sequence of tasks over a growing knowledge base.

For each task in order: SimKnoT (or a baseline) against the knowledge base as it is now (the
first task of an empty one learns from scratch), the scratch baseline on the same seeds
(Eq. 6.1 needs it), the SPEC §2 metrics, consolidation of the task's policy and data, and the
forgetting check of every entry. Selection uses data only: task names never reach it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from workers.core.envs import TaskSpec, describe_env, make_env
from workers.core.envs.rewards import env_family
from workers.core.knowledge import KnowledgeBase
from workers.core.knowledge.forgetting import ForgettingRecord, check_forgetting
from workers.core.metrics import compare_to_scratch, dominance_periods, sequence_score
from workers.core.sac import Callback
from workers.core.stopping import StoppedError
from workers.core.tabular.budget import tabular_budget
from workers.core.tabular.qlearning import curve_of, learn_from_scratch
from workers.core.tabular.transfer import Score, ValueSource, run_value_transfer
from workers.core.transfer import budget_for, run_transfer


@dataclass(frozen=True)
class LifelongTask:
    """One task of a sequence (``name`` is for people; selection never sees it)."""

    name: str
    spec: TaskSpec
    threshold: float | None = None


@dataclass
class StepResult:
    """What one step of the sequence produced."""

    position: int
    task: LifelongTask
    similarity: dict[str, float]
    """Entry id → Eq. 5.12 score, averaged over the seeds."""
    chosen: str | None
    """The entry most seeds transferred from (``None``: learned from scratch)."""
    steps: list[int]
    curves: np.ndarray
    """Mean evaluation return per seed, ``(seeds, points)``."""
    scratch_curves: np.ndarray | None
    phases: list[dict[str, Any]]
    metrics: dict[str, Any]
    entry_id: str
    forgetting: list[ForgettingRecord] = field(default_factory=list)
    kind: str = "continuous"
    """``"continuous"`` (curves over env steps) or ``"discrete"`` (over training episodes)."""

    def summary(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "position": self.position,
            "kind": self.kind,
            "task": {"name": self.task.name, **self.task.spec.to_dict()},
            "similarity": self.similarity,
            "chosen_entry": self.chosen,
            "entry_id": self.entry_id,
            "phases": self.phases,
            "metrics": self.metrics,
            "curve": {"steps": self.steps, "mean_returns_per_seed": self.curves.tolist()},
            "scratch_curve": None
            if self.scratch_curves is None
            else {"steps": self.steps, "mean_returns_per_seed": self.scratch_curves.tolist()},
            "forgetting": [{**vars(r), "change": r.change} for r in self.forgetting],
        }


def sequence_summary(results: Sequence[StepResult]) -> dict[str, Any]:
    """The sequence's Eq. 6.1 score (summed ratios) and its steps."""
    score, undefined = sequence_score(
        r.metrics.get("total_reward_ratio") for r in results if r.scratch_curves is not None
    )
    guarded = [r.metrics["guard"] for r in results if r.metrics.get("guard") is not None]
    return {
        "total_reward_ratio_sum": score,
        "undefined_ratios": undefined,
        "guard_fired": sum(bool(g["fired"]) for g in guarded),
        "guard_asked": len(guarded),
        "steps": [r.summary() for r in results],
    }


def most_chosen(chosen: Sequence[str | None]) -> str | None:
    """The source most seeds chose (ties: the one the lowest seed chose); ``None``: none."""
    found = Counter(c for c in chosen if c is not None).most_common(1)
    return found[0][0] if found else None


def is_discrete(spec: TaskSpec) -> bool:
    """Whether a task's (possibly discretised) spaces are both discrete: Chapter 4's kind."""
    env = make_env(spec)
    try:
        return isinstance(env.observation_space, gym.spaces.Discrete) and isinstance(
            env.action_space, gym.spaces.Discrete
        )
    finally:
        env.close()


def run_lifelong(
    tasks: Sequence[LifelongTask],
    knowledge_base: KnowledgeBase,
    method: str,
    budget: str | dict[str, Any],
    seeds: Sequence[int],
    baseline: bool = True,
    callback: Callable[[int, str], Callback | None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    on_step: Callable[[StepResult], None] | None = None,
    guard: bool = False,
    discrete_similarity: Score = "state",
) -> list[StepResult]:
    """Learn ``tasks`` in order against ``knowledge_base``, consolidating each one.

    Continuous tasks run ``method`` (Chapter 5); discrete ones, Chapter 4's value-based
    similarity and Q transfer, against the discrete entries only.

    Args:
        tasks: The sequence.
        knowledge_base: Grows by one entry per task (it may start filled: Table 6.1).
        method: ``simknot``, ``simknot-lss``, ``sac`` or ``sac-fbo`` (continuous tasks).
        budget: A profile or an override object (phases follow each task's env family).
        seeds: Stacked target seeds, the same for the transfer and its scratch baseline.
        baseline: Also learn each task from scratch (``sac``) for Eq. 6.1.
        callback: ``(position, run name) → callback`` for the core's training events.
        should_stop: Cooperative cancel, asked inside every phase of every step: a stopped
            step is neither consolidated nor returned (the steps before it are).
        on_step: Called with each step's result as soon as it is done.
        guard: Learn a task from scratch when no entry beats the null score
            (``workers.core.transfer.guard``).
        discrete_similarity: ``"state"`` (mean of I^S) or ``"action"`` (mean of I^A) chooses
            a discrete target's source.
    """
    results: list[StepResult] = []
    for position, task in enumerate(tasks):
        if should_stop is not None and should_stop():
            break
        try:
            if is_discrete(task.spec):
                result = _discrete_step(
                    position, task, knowledge_base, budget, seeds, baseline,
                    discrete_similarity, should_stop,
                )  # fmt: skip
            else:
                result = _continuous_step(
                    position, task, knowledge_base, method, budget, seeds, baseline, callback,
                    should_stop, guard,
                )  # fmt: skip
        except StoppedError:
            break
        results.append(result)
        if on_step is not None:
            on_step(result)
    return results


def _discrete_step(
    position: int,
    task: LifelongTask,
    knowledge_base: KnowledgeBase,
    budget: str | dict[str, Any],
    seeds: Sequence[int],
    baseline: bool,
    score: Score,
    should_stop: Callable[[], bool] | None,
) -> StepResult:
    """One discrete task: Chapter 4's transfer, its Q-learning baseline, the Q table stored."""
    resolved = tabular_budget(budget)
    sources = [ValueSource(e.id, e.q_table()) for e in knowledge_base.entries("discrete")]
    transfer = run_value_transfer(
        task.spec, sources, resolved, seeds, score, should_stop=should_stop
    )
    learner = transfer.learner
    try:
        if not transfer.completed:
            raise StoppedError(f"step {position} was stopped")
        episodes, curves = curve_of(learner)
        steps = episodes.tolist()
        similarity = {
            source.id: float(
                np.mean([getattr(row[source.id], f"{score}_score") for row in transfer.similarity])
            )
            for source in sources
        }
        chosen = most_chosen(transfer.chosen)
        metrics: dict[str, Any] = {
            "transferred": transfer.transferred,
            "guard": None,
            "value_similarity": {
                source.id: {
                    "state": float(
                        np.mean([r[source.id].state_score for r in transfer.similarity])
                    ),
                    "action": float(
                        np.mean([r[source.id].action_score for r in transfer.similarity])
                    ),
                }
                for source in sources
            },
        }
        scratch_curves = None
        if baseline:
            scratch = learn_from_scratch(
                task.spec, seeds, resolved.q_learning(), should_stop=should_stop
            )
            if not scratch.completed:
                raise StoppedError(f"the baseline of step {position} was stopped")
            scratch_curves = scratch.curve
            metrics.update(
                scratch_metrics(
                    steps, curves, scratch.episodes.tolist(), scratch_curves, task.threshold
                )
            )
        env = make_env(task.spec)
        try:
            env_info = describe_env(env)
        finally:
            env.close()
        entry = knowledge_base.add_q_table(
            learner.q[0], task.spec, env_info, float(curves[0, -1]), int(learner.env_steps[0]),
            seed=seeds[0], extra={"name": task.name},
        )  # fmt: skip
    finally:
        learner.close()
    result = StepResult(
        position, task, similarity, chosen, steps, curves, scratch_curves,
        [vars(p) for p in transfer.phases], metrics, entry.id, kind="discrete",
    )  # fmt: skip
    result.forgetting = check_forgetting(
        knowledge_base.entries(), resolved.eval_episodes, seeds[0], should_stop
    )
    return result


def scratch_metrics(
    steps: list[int],
    curves: np.ndarray,
    scratch_steps: list[int],
    scratch_curves: np.ndarray,
    threshold: float | None,
) -> dict[str, Any]:
    """SPEC §2's metrics against the scratch baseline, and Table 5.1's periods (2+ seeds)."""
    report = compare_to_scratch(
        steps, curves.mean(axis=0), scratch_steps, scratch_curves.mean(axis=0), threshold
    )
    metrics: dict[str, Any] = report.to_dict()
    if curves.shape[0] >= 2 and steps == scratch_steps:
        periods = dominance_periods(steps, {"transfer": curves, "scratch": scratch_curves})
        metrics["significant_periods"] = [vars(p) for p in periods]
    return metrics


def _continuous_step(
    position: int,
    task: LifelongTask,
    knowledge_base: KnowledgeBase,
    method: str,
    budget: str | dict[str, Any],
    seeds: Sequence[int],
    baseline: bool,
    callback: Callable[[int, str], Callback | None] | None,
    should_stop: Callable[[], bool] | None,
    guard: bool,
) -> StepResult:
    """One continuous task: ``method`` against the continuous entries (Chapters 5-6)."""
    env = make_env(task.spec)
    resolved = budget_for(budget, env_family(env))
    env.close()

    def events(name: str) -> Callback | None:
        return callback(position, name) if callback is not None else None

    transfer = run_transfer(
        task.spec,
        knowledge_base.entries("continuous"),
        method,
        resolved,
        seeds,
        callback=events("transfer"),
        should_stop=should_stop,
        guard=guard,
    )
    trainer = transfer.trainer
    if transfer.stopped:
        trainer.close()
        raise StoppedError(f"step {position} was stopped")
    steps = list(trainer.curve.steps)
    curves = trainer.curve.mean_returns().T
    scores: dict[str, list[float]] = {}
    for row in transfer.similarity:
        for entry_id, pair in row.items():
            scores.setdefault(entry_id, []).append(pair.similarity.score)
    chosen = most_chosen(transfer.chosen)
    metrics: dict[str, Any] = {
        "transferred": transfer.transferred,
        "guard": None if transfer.guard is None else vars(transfer.guard),
    }
    scratch_curves = None
    if baseline and method != "sac":
        scratch = run_transfer(
            task.spec,
            [],
            "sac",
            resolved,
            seeds,
            callback=events("baseline"),
            should_stop=should_stop,
        )
        scratch_curves = scratch.trainer.curve.mean_returns().T
        scratch.trainer.close()
        if scratch.stopped:
            trainer.close()
            raise StoppedError(f"the baseline of step {position} was stopped")
        metrics.update(scratch_metrics(steps, curves, steps, scratch_curves, task.threshold))
    final = float(curves[0, -1]) if curves.size else None
    try:
        entry = knowledge_base.add(
            trainer.dataset(0),
            trainer.policy(0),
            task.spec,
            describe_env(trainer.envs[0]),
            final,
            resolved.model_config(),
            seed=seeds[0],
            extra={"name": task.name},
            should_stop=should_stop,
        )
    finally:
        trainer.close()
    result = StepResult(
        position,
        task,
        {k: float(np.mean(v)) for k, v in scores.items()},
        chosen,
        steps,
        curves,
        scratch_curves,
        [vars(p) for p in transfer.phases],
        metrics,
        entry.id,
    )
    result.forgetting = check_forgetting(
        knowledge_base.entries(), resolved.eval_episodes, seeds[0], should_stop
    )
    return result
