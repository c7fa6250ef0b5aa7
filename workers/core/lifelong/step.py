"""One step of Chapter 6's lifelong loop, and the loop: the same code offline and in a job.

A step, for one task against the knowledge base as it is now (the first task of an empty one
learns from scratch):

1. learn it: SimKnoT or a baseline method (continuous tasks, Chapters 5-6), or Chapter 4's
   value-based similarity and Q transfer (discrete tasks, against the discrete entries only);
2. have its scratch baseline on the same seeds, when Eq. 6.1 is asked for (reused, or trained
   beside or after the transfer run: ``workers.core.lifelong.baseline``), and measure the
   SPEC §2 metrics against it;
3. consolidate seed 0's policy and data (or Q table) as a new entry;
4. re-evaluate every entry's policy on its own task (forgetting, SPEC §1; the loop keeps
   the returns of the entries it evaluated before, which cannot have changed).

While a step learns, the next continuous step's sampling phase may train in another process,
and the sequence's baselines in a lane of their own (``workers.core.lifelong.ahead``); a step
computes what it would have computed without them. Selection uses data only: task names never
reach it. What differs between ``simknot lifelong`` and the ``sequence`` job is behind the
ports of ``workers.core.lifelong.ports``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from workers.core.envs import is_discrete_task, probe_task
from workers.core.knowledge import KnowledgeEntry
from workers.core.knowledge.forgetting import ForgettingMemo, check_forgetting
from workers.core.lifelong.ahead import (
    SAMPLING_METHODS,
    SamplingAhead,
    StepAhead,
    continuous_budget,
    plan_baseline_lane,
    samples_ahead,
)
from workers.core.lifelong.apgt_step import learn_apgt
from workers.core.lifelong.background import BaselineLane
from workers.core.lifelong.baseline import spare_cores
from workers.core.lifelong.learner import StepReport, learn_continuous_step
from workers.core.lifelong.measures import (
    area_under,
    lineage,
    public_id,
    recording,
    scratch_metrics,
)
from workers.core.lifelong.ports import (
    Knowledge,
    Learned,
    LifelongSettings,
    LifelongTask,
    StepKind,
    StepPorts,
    StepResult,
    TrainingRun,
    public_ids,
)
from workers.core.lifelong.shared_sampling import (
    PublishedSampling,
    SharedSamplings,
    sampling_key,
)
from workers.core.sac.events import Callback
from workers.core.stopping import StoppedError
from workers.core.tabular.budget import tabular_budget_for
from workers.core.tabular.qlearning import curve_of, learn_from_scratch
from workers.core.tabular.value_transfer import ValueSource, run_value_transfer
from workers.core.transfer import TransferBudget, TransferHooks, TransferRequest, run_transfer
from workers.core.transfer.cells import mean_over_seeds, most_chosen, row_details
from workers.core.transfer.record import transfer_slot_record
from workers.core.transfer.shortlist import Screening
from workers.core.transfer.simknot import TransferResult


def run_lifelong(
    tasks: Sequence[LifelongTask], settings: LifelongSettings, ports: StepPorts
) -> list[StepResult]:
    """Learn ``tasks`` in order, each step consolidated before the next one starts.

    A stopped step (``ports.should_stop``) is neither consolidated nor returned; the steps
    before it are. Steps the sink says are done (a redelivered job) are skipped.
    """
    results: list[StepResult] = []
    share = SharedSamplings.temporary()  # sampling phases for the lane's baselines
    lane, lane_jobs = _baseline_lane(tasks, settings, ports, share)
    sampled: SamplingAhead | PublishedSampling | None = None  # the next step's sampling phase
    evaluated = ForgettingMemo()  # the frozen entries' returns, evaluated once per run
    try:
        for position, task in enumerate(tasks):
            if _stopped(ports):
                break
            if ports.sink.done_before(position):
                continue
            ports.sink.started(position, task)
            baseline = None if lane is None or position not in lane_jobs else lane.job(
                lane_jobs[position]
            )  # fmt: skip
            mine = StepAhead(sampled, baseline, lane)
            publish = share if position + 1 in lane_jobs else None
            sampled = _sample_next(tasks, position + 1, settings, ports, publish)
            try:
                result = lifelong_step(position, task, settings, ports, mine, evaluated)
            except StoppedError:
                break
            results.append(result)
            ports.sink.finished(result)
    finally:
        if sampled is not None:
            sampled.close()
        if lane is not None:
            lane.close()
        share.remove()
    return results


def _baseline_lane(
    tasks: Sequence[LifelongTask],
    settings: LifelongSettings,
    ports: StepPorts,
    share: SharedSamplings,
) -> tuple[BaselineLane | None, dict[int, int]]:
    """The lane that trains the sequence's baselines ahead (``None``: none to train)."""
    jobs, positions = plan_baseline_lane(
        tasks, settings, lambda: bool(ports.entries.entries("continuous")), ports.baselines,
        ports.sink.done_before,
    )  # fmt: skip
    return (BaselineLane(jobs, share.directory) if jobs else None), positions


def _sample_next(
    tasks: Sequence[LifelongTask],
    position: int,
    settings: LifelongSettings,
    ports: StepPorts,
    share: SharedSamplings | None = None,
) -> SamplingAhead | PublishedSampling | None:
    """Start the sampling phase of step ``position`` when it has one worth training ahead.

    ``share``: where to publish it too, for the step's baseline in the lane.
    """
    if position >= len(tasks) or settings.method not in SAMPLING_METHODS:
        return None
    spec = tasks[position].spec
    budget = continuous_budget(spec, settings)
    if budget is None or not samples_ahead(settings.sample_ahead, budget, spare_cores()):
        return None
    if ports.sink.done_before(position):
        return None
    if share is not None:
        published = share.take(sampling_key(spec, budget, settings.seeds))
        if published is not None:  # the step's baseline in the lane trained it first
            return PublishedSampling(published)
    return SamplingAhead(spec, budget, settings.seeds, budget.sac_config(), share)


def lifelong_step(
    position: int,
    task: LifelongTask,
    settings: LifelongSettings,
    ports: StepPorts,
    ahead: StepAhead | None = None,
    evaluated: ForgettingMemo | None = None,
) -> StepResult:
    """One step (see the module docstring); raises ``StoppedError`` if it was stopped.

    ``ahead``: what ``run_lifelong`` started for this step before it (its sampling phase,
    its baseline); the step continues from it, and closes it. ``evaluated``: the forgetting
    returns of the run's earlier steps, reused for the entries they evaluated.
    """
    ahead = ahead or StepAhead()
    kind: StepKind = "discrete" if is_discrete_task(task.spec) else "continuous"
    entries = ports.entries.entries(kind)
    try:
        if kind == "discrete" or settings.method == "apgt":
            learn = learn_discrete if kind == "discrete" else learn_apgt
            learned = learn(position, task, entries, settings, ports)
        else:
            learned = learn_continuous(position, task, entries, settings, ports, ahead)
    finally:
        ahead.close()  # taken by the transfer run and the baseline, or not needed
    try:
        ports.sink.measured(learned.result)
        ports.sink.entering(position, "consolidating")
        entry_id = ports.consolidator.store(learned.knowledge, ports.should_stop)
    finally:
        learned.close()
    ports.sink.entering(position, "evaluating")
    everything = ports.entries.entries()
    records = check_forgetting(
        list(everything.values()), learned.result.eval_episodes, settings.seeds[0],
        ports.should_stop, evaluated,
    )  # fmt: skip
    to_public = public_ids(everything)
    forgetting = [replace(r, entry_id=to_public[r.entry_id]) for r in records]
    return replace(learned.result, entry_id=entry_id, forgetting=forgetting)


@dataclass(frozen=True)
class SimKnoTLearner:
    """Algorithm 1 (or a SAC baseline method) as a step's learner, in the budget's mode.

    The transfer slot's mode is the budget's ``transfer_mode`` (``workers.core.transfer.modes``),
    so a mode needs nothing here; the step records it with the judge's verdicts.
    """

    settings: LifelongSettings
    ports: StepPorts
    ahead: StepAhead

    @property
    def method(self) -> str:
        """The sequence's method."""
        return self.settings.method

    def learn(
        self,
        run: TrainingRun,
        entries: Mapping[str, KnowledgeEntry],
        budget: TransferBudget,
        callback: Callback,
    ) -> TransferResult:
        """``run_transfer`` against the entries (its pairs scored as the ports say)."""
        ports, settings, sampled = self.ports, self.settings, self.ahead.sampled
        hooks = TransferHooks(
            callback=callback,
            should_stop=ports.should_stop,
            score_entries=ports.entries.scorer(run, budget) if entries else None,
        )
        request = TransferRequest(
            run.task.spec, list(entries.values()), settings.method, budget, settings.seeds,
            guard=settings.guard,
            sampled=None if sampled is None else sampled.take(ports.should_stop),
        )  # fmt: skip
        return run_transfer(request, hooks)

    def report(self, outcome: TransferResult, to_public: Mapping[str, str]) -> StepReport:
        """The similarity row, the choice, the guard, the shortlist and the transfer slot."""
        similarity = mean_over_seeds(outcome.similarity, lambda pair: pair.similarity.score)
        details = row_details(outcome.similarity, dict(to_public))
        metrics: dict[str, Any] = {
            "transferred": outcome.transferred,
            "guard": None if outcome.guard is None else vars(outcome.guard),
            "screening": _public_screening(outcome.screening, to_public),
            "skill_check": None if outcome.skill_check is None else outcome.skill_check.to_dict(),
            "sampled_ahead": self.ahead.sampled is not None,
            "sampled_by_lane": isinstance(self.ahead.sampled, PublishedSampling),
            **transfer_slot_record(outcome, to_public),
        }
        return StepReport(
            {str(to_public[k]): v for k, v in similarity.items()}, details,
            public_id(most_chosen(outcome.chosen), to_public),
            [vars(p) for p in outcome.phases], metrics,
        )  # fmt: skip


def learn_continuous(
    position: int,
    task: LifelongTask,
    entries: Mapping[str, KnowledgeEntry],
    settings: LifelongSettings,
    ports: StepPorts,
    ahead: StepAhead | None = None,
) -> Learned:
    """``settings.method`` against the continuous entries, and its SAC baseline.

    ``ahead``: what was started for the step before it (``workers.core.lifelong.ahead``).
    """
    ahead = ahead or StepAhead()
    learner = SimKnoTLearner(settings, ports, ahead)
    return learn_continuous_step(position, task, entries, settings, ports, learner, ahead)


def learn_discrete(
    position: int,
    task: LifelongTask,
    entries: Mapping[str, KnowledgeEntry],
    settings: LifelongSettings,
    ports: StepPorts,
) -> Learned:
    """Chapter 4's transfer against the discrete entries, and its Q-learning baseline."""
    budget = tabular_budget_for(settings.budget)
    score = settings.discrete_similarity
    sources = [ValueSource(entry.id, entry.q_table()) for entry in entries.values()]
    transfer_run = TrainingRun(
        position, "transfer", f"value-{score}", budget.episodes, budget.to_dict(), task,
        _transfer_share(settings, "discrete"),
    )  # fmt: skip
    with recording(ports, transfer_run) as recorder:
        transfer = run_value_transfer(
            task.spec, sources, budget, settings.seeds, score, on_eval=recorder.on_eval,
            on_phase=recorder.on_phase, should_stop=ports.should_stop,
        )  # fmt: skip
    learner = transfer.learner
    try:
        if not transfer.completed:
            raise StoppedError(f"step {position} was stopped")
        episodes, curves = curve_of(learner)
        steps = episodes.tolist()
        to_public = public_ids(entries)
        state = mean_over_seeds(transfer.similarity, lambda s: s.state_score)
        action = mean_over_seeds(transfer.similarity, lambda s: s.action_score)
        chosen_scores = state if score == "state" else action
        metrics: dict[str, Any] = {
            "total_reward": area_under(steps, curves),
            "transferred": transfer.transferred,
            "guard": None,  # the guard is a continuous-task option
            "screening": None,  # discrete similarity is cheap: every entry is scored
            "similarity_score": score,
            "value_similarity": {
                to_public[k]: {"state": state[k], "action": action[k]} for k in state
            },
        }
        scratch_steps, scratch_curves = None, None
        if settings.runs_baseline("discrete"):
            baseline = replace(
                transfer_run, role="baseline", method="q-learning", span=(transfer_run.span[1], 1.0)
            )
            scratch_steps, scratch_curves = _q_learning_baseline(
                task, budget, settings, ports, baseline
            )
            metrics.update(
                scratch_metrics(steps, curves, scratch_steps, scratch_curves, task.threshold)
            )
        chosen = public_id(most_chosen(transfer.chosen), to_public)
        result = StepResult(
            position, task, "discrete", {to_public[k]: v for k, v in chosen_scores.items()}, {},
            chosen, steps, curves, scratch_steps, scratch_curves,
            [vars(p) for p in transfer.phases], metrics, budget.eval_episodes,
        )  # fmt: skip
        knowledge = Knowledge(
            "discrete", position, task, probe_task(task.spec), float(curves[0, -1]),
            settings.seeds[0], lineage(task, chosen, {}), q_table=learner.q[0],
            env_steps=int(learner.env_steps[0]),
        )  # fmt: skip
    except BaseException:
        learner.close()
        raise
    return Learned(result, knowledge, learner.close)


def _q_learning_baseline(
    task: LifelongTask, budget: Any, settings: LifelongSettings, ports: StepPorts, run: TrainingRun
) -> tuple[list[int], np.ndarray]:
    """Q-learning from zero tables on the same seeds: ``(episodes, curves)``."""
    with recording(ports, run) as recorder:
        recorder.on_phase("baseline")
        scratch = learn_from_scratch(
            task.spec, settings.seeds, budget.q_learning(), recorder.on_eval, ports.should_stop
        )
    if not scratch.completed:
        raise StoppedError(f"the baseline of step {run.position} was stopped")
    return scratch.episodes.tolist(), scratch.curve


def _public_screening(
    screening: Screening | None, to_public: Mapping[str, str]
) -> dict[str, Any] | None:
    """The shortlist by public entry ids (``None``: every entry was aligned)."""
    if screening is None:
        return None
    return {
        "k": screening.k,
        "scores": {to_public[e]: score for e, score in screening.scores.items()},
        "kept": [to_public[e] for e in screening.kept],
    }


DISCRETE_TRANSFER_SHARE = 0.5
"""The share of a discrete step's progress its transfer run covers when a baseline follows
(a continuous step's depends on where its baseline comes from: ``lifelong.scratch``)."""


def _transfer_share(settings: LifelongSettings, kind: StepKind) -> tuple[float, float]:
    return (0.0, DISCRETE_TRANSFER_SHARE if settings.runs_baseline(kind) else 1.0)


def _stopped(ports: StepPorts) -> bool:
    return ports.should_stop is not None and ports.should_stop()
