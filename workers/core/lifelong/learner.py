"""One skeleton for every continuous step: learn, measure against scratch, keep the knowledge.

A continuous step runs one learner against the entries (SimKnoT's Algorithm 1, whatever its
transfer mode, or APGT) while its SAC scratch baseline is reused, trained beside it or after
it; then it measures SPEC §2's metrics against that baseline and hands seed 0's policy, data,
state values and (SAC) critics to the consolidator. Everything but the learning itself is
here, once (:func:`learn_continuous_step`); a learner is a small object that says how it
learns and what it reports (:class:`StepLearner`): ``workers.core.lifelong.step`` and
``workers.core.lifelong.apgt_step`` each define one.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

from workers.core.envs.factory import task_family
from workers.core.knowledge import KnowledgeEntry
from workers.core.lifelong.ahead import StepAhead
from workers.core.lifelong.background import BaselineLane
from workers.core.lifelong.measures import (
    area_under,
    lineage,
    recording,
    scratch_metrics,
)
from workers.core.lifelong.ports import (
    Knowledge,
    Learned,
    LifelongSettings,
    LifelongTask,
    StepPorts,
    StepResult,
    TrainingRun,
    public_ids,
)
from workers.core.lifelong.scratch import ScratchBaseline
from workers.core.nn.device import resolve_device
from workers.core.ppo import PPOTrainer
from workers.core.sac import SACTrainer
from workers.core.sac.events import Callback, TrainingEvent
from workers.core.stopping import StoppedError
from workers.core.transfer import TransferBudget, budget_for


class Outcome(Protocol):
    """What a learner's run leaves: its trainer and whether it was stopped."""

    @property
    def trainer(self) -> SACTrainer | PPOTrainer:
        """The trained learner (its curve, its seed 0 to consolidate)."""
        ...

    @property
    def stopped(self) -> bool:
        """Whether the run was stopped before its end."""
        ...


@dataclass
class StepReport:
    """What a learner reports of its run, by public entry ids."""

    similarity: dict[str, float]
    """Entry id → the step's similarity score (empty where the learner scores none)."""
    details: dict[str, dict[str, Any]]
    """Entry id → the cell's references, margin and diagnostics."""
    chosen: str | None
    """The entry most seeds transferred from (``None``: none)."""
    phases: list[dict[str, Any]]
    metrics: dict[str, Any] = field(default_factory=dict)
    """The learner's own metrics (its transfer slot, its selections, ...)."""


class StepLearner(Protocol):
    """How one continuous step learns: its method, its run, its report."""

    @property
    def method(self) -> str:
        """The method's name, as runs record it."""
        ...

    def learn(
        self,
        run: TrainingRun,
        entries: Mapping[str, KnowledgeEntry],
        budget: TransferBudget,
        callback: Callback,
    ) -> Outcome:
        """Learn ``run.task`` against ``entries``, every event to ``callback``."""
        ...

    def report(self, outcome: Any, to_public: Mapping[str, str]) -> StepReport:
        """What the step records of ``outcome`` (a finished, unstopped run)."""
        ...


def learn_continuous_step(
    position: int,
    task: LifelongTask,
    entries: Mapping[str, KnowledgeEntry],
    settings: LifelongSettings,
    ports: StepPorts,
    learner: StepLearner,
    ahead: StepAhead | None = None,
) -> Learned:
    """``learner`` against the continuous entries, and its SAC baseline.

    ``ahead``: what was started for the step before it (``workers.core.lifelong.ahead``).
    """
    ahead = ahead or StepAhead()
    budget = budget_for(settings.budget, task_family(task.spec))
    resolve_device(budget.device)  # before the baseline starts beside it
    run = TrainingRun(
        position, "transfer", learner.method, budget.total_steps, budget.to_dict(), task
    )
    baseline = None
    if settings.runs_baseline("continuous"):
        baseline = ScratchBaseline(run, budget, settings, ports, bool(entries), ahead.baseline)
        run = replace(run, span=(0.0, baseline.transfer_share))
    try:
        with contextlib.ExitStack() as stack:
            recorder = stack.enter_context(recording(ports, run))
            callback: Callback = recorder if baseline is None else stack.enter_context(
                baseline.following(recorder)
            )  # fmt: skip
            if ahead.lane is not None:
                callback = _draining(callback, ahead.lane)
            outcome = learner.learn(run, entries, budget, callback)
    except BaseException:
        if baseline is not None:
            baseline.close()
        raise
    trainer = outcome.trainer
    try:
        if outcome.stopped:
            raise StoppedError(f"step {position} was stopped")
        steps, curves = list(trainer.curve.steps), trainer.curve.mean_returns().T
        scratch = None if baseline is None else baseline.finish(steps, curves)
        report = learner.report(outcome, public_ids(entries))
        metrics: dict[str, Any] = {"total_reward": area_under(steps, curves), **report.metrics}
        if scratch is not None:
            metrics.update(
                scratch_metrics(steps, curves, scratch.steps, scratch.curves, task.threshold)
            )
            metrics["baseline"] = scratch.record()
        result = StepResult(
            position, task, "continuous", report.similarity, report.details, report.chosen,
            steps, curves, None if scratch is None else scratch.steps,
            None if scratch is None else scratch.curves, report.phases, metrics,
            budget.eval_episodes,
        )  # fmt: skip
        knowledge = Knowledge.of_training(
            trainer, position, task, float(curves[0, -1]) if curves.size else None,
            lineage(task, report.chosen, report.details), budget.model_config(),
        )  # fmt: skip
    except BaseException:
        if baseline is not None:
            baseline.close()
        trainer.close()
        raise
    return Learned(result, knowledge, trainer.close)


def _draining(callback: Callback, lane: BaselineLane) -> Callback:
    """``callback``, reading the lane's replies on the way (it never waits on a full pipe)."""

    def drain(event: TrainingEvent) -> None:
        callback(event)
        lane.read()

    return drain
