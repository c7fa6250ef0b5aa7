"""The lifelong loop of Chapter 6, offline: a sequence of tasks over a growing knowledge base.

For each task in order: SimKnoT (or a baseline) against the knowledge base as it is now (the
first task of an empty one learns from scratch), the scratch baseline on the same seeds
(Eq. 6.1 needs it), the SPEC §2 metrics, consolidation of the task's policy and data, and the
forgetting check of every entry. Selection uses data only: task names never reach it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workers.core.envs import TaskSpec, describe_env, make_env
from workers.core.envs.rewards import env_family
from workers.core.knowledge import KnowledgeBase
from workers.core.knowledge.forgetting import ForgettingRecord, check_forgetting
from workers.core.metrics import compare_to_scratch, dominance_periods, sequence_score
from workers.core.sac import Callback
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

    def summary(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "position": self.position,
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
) -> list[StepResult]:
    """Learn ``tasks`` in order against ``knowledge_base``, consolidating each one.

    Args:
        tasks: The sequence.
        knowledge_base: Grows by one entry per task (it may start filled: Table 6.1).
        method: ``simknot``, ``simknot-lss``, ``sac`` or ``sac-fbo``.
        budget: A profile or an override object (phases follow each task's env family).
        seeds: Stacked target seeds, the same for the transfer and its scratch baseline.
        baseline: Also learn each task from scratch (``sac``) for Eq. 6.1.
        callback: ``(position, run name) → callback`` for the core's training events.
        should_stop: Cooperative cancel.
        on_step: Called with each step's result as soon as it is done.
        guard: Learn a task from scratch when no entry beats the null score
            (``workers.core.transfer.guard``).
    """
    results: list[StepResult] = []
    for position, task in enumerate(tasks):
        if should_stop is not None and should_stop():
            break
        env = make_env(task.spec)
        resolved = budget_for(budget, env_family(env))
        env.close()

        def events(name: str, position: int = position) -> Callback | None:
            return callback(position, name) if callback is not None else None

        transfer = run_transfer(
            task.spec,
            knowledge_base.entries(),
            method,
            resolved,
            seeds,
            callback=events("transfer"),
            should_stop=should_stop,
            guard=guard,
        )
        trainer = transfer.trainer
        steps = list(trainer.curve.steps)
        curves = trainer.curve.mean_returns().T
        scores: dict[str, list[float]] = {}
        for row in transfer.similarity:
            for entry_id, pair in row.items():
                scores.setdefault(entry_id, []).append(pair.similarity.score)
        chosen_ids = [c for c in transfer.chosen if c is not None]
        chosen = max(set(chosen_ids), key=chosen_ids.count) if chosen_ids else None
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
            report = compare_to_scratch(
                steps, curves.mean(axis=0), steps, scratch_curves.mean(axis=0), task.threshold
            )
            metrics.update(report.to_dict())
            if len(seeds) >= 2:
                periods = dominance_periods(steps, {method: curves, "scratch": scratch_curves})
                metrics["significant_periods"] = [vars(p) for p in periods]
        final = float(curves[0, -1]) if curves.size else None
        entry = knowledge_base.add(
            trainer.dataset(0),
            trainer.policy(0),
            task.spec,
            describe_env(trainer.envs[0]),
            final,
            resolved.model_config(),
            seed=seeds[0],
            extra={"name": task.name},
        )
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
            knowledge_base.entries(), resolved.eval_episodes, seeds[0]
        )
        results.append(result)
        if on_step is not None:
            on_step(result)
    return results
