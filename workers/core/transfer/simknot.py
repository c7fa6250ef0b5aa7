"""SimKnoT, Algorithms 1 and 2, and its baselines, for S stacked target seeds.

For each method the target SAC runs the same phases at the same steps:

1. ``sampling``: SAC for ``I_preTL`` steps (data D).
2. ``simknot`` / ``simknot-lss`` only: for each seed, align its D with every entry
   (``aligning``) and score them (``similarity``), then pick the most (``simknot``) or least
   (``simknot-lss``) similar entry. Where an entry's spaces have the target's sizes, the
   identity's score stands in for the learned map's when it is higher (the budget's
   ``identity_candidate``: :mod:`.candidates`). ``sac`` and ``sac-fbo`` skip this.
3. ``judging`` (``simknot`` with ``budget.judge_candidates`` > 0, every mode but ``seed`` by
   default): each seed's best (entry, map) candidates by Eq. 5.12 act ``judge_steps`` env
   steps each on the target, and its own policy too; the best one is kept if it beats the
   seed's own, else the seed transfers nothing (:mod:`.judge`). Its steps are real target
   steps (they count in ``total_steps`` and the curves).
4. ``transfer``: ``I_TL`` steps in which the kept source enters the target's learner as the
   budget's ``transfer_mode`` says (:mod:`.modes`): ``seed`` acts with the source policy
   through the maps (Algorithm 2) while the target SAC learns; ``warm-start`` starts the
   target's actor and critics as the source and lets it act and explore; ``roll-in`` lets the
   source act the first part of each episode. The baselines run plain SAC over those steps.
   The period's episodes are then tested against a uniform-random and a constant policy's
   (``skill_check``).
5. ``fbo``: E fixed-buffer updates (``simknot``, ``simknot-lss``, ``sac-fbo``; not ``sac``).
6. ``training``: plain SAC to ``total_steps``.

Each seed aligns its own data (seeds are independent runs of the algorithm, so each picks its
own source). With an empty knowledge base the SimKnoT methods have nothing to transfer and run
as ``sac`` (the first task of a lifelong sequence learns from scratch); ``TransferResult``
says so in ``transferred``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, get_args

from workers.core.correspondence.affine import AffineMap
from workers.core.dataset import Dataset
from workers.core.envs import TaskSpec, task_family
from workers.core.knowledge.base import KnowledgeEntry
from workers.core.knowledge.prepared import PreparedData, prepare
from workers.core.models.regression import ModelConfig, Regressors
from workers.core.nn.device import describe_device, resolve_device
from workers.core.reba.config import ReBAConfig
from workers.core.sac import Callback, ProgressEvent, SACConfig, SACTrainer
from workers.core.sac.events import BehaviourPolicy, SharedActing, TrainingEvent
from workers.core.stopping import StopCheck, StoppedError
from workers.core.transfer.budget import TransferBudget, budget_for
from workers.core.transfer.candidates import prefer_best_maps
from workers.core.transfer.guard import GuardDecision, decide, null_score
from workers.core.transfer.judge import Verdict, judge
from workers.core.transfer.modes import set_up_period
from workers.core.transfer.pairwise import (
    PairInputs,
    PairResult,
    align_and_score,
    train_target_models,
)
from workers.core.transfer.plan import TransferPlan, candidates, chosen_plan
from workers.core.transfer.shortlist import Screening, screen
from workers.core.transfer.skill_check import SkillCheck, check_transferred_skill
from workers.core.transfer.skill_ratio import SkillRatio, measure_skill_ratio

Method = Literal["simknot", "simknot-lss", "sac", "sac-fbo"]
METHODS: tuple[str, ...] = get_args(Method)


@dataclass(frozen=True)
class Phase:
    """One phase of a run: env steps ``[start_step, end_step)`` and updates taken."""

    name: str
    start_step: int
    end_step: int
    updates: int
    seconds: float


@dataclass
class SampledStart:
    """A run's ``sampling`` phase, trained elsewhere (another process), to continue from.

    ``trainer`` is where that phase left off (restored from its checkpoint, so the rest of
    the run is the one it would have been had the phase run here); ``events`` are the phase's
    training events, replayed to the run's callback in their order.
    """

    trainer: SACTrainer
    phase: Phase
    events: list[TrainingEvent]


@dataclass
class TransferResult:
    """A finished (or stopped) transfer run."""

    method: str
    budget: TransferBudget
    trainer: SACTrainer
    phases: list[Phase] = field(default_factory=list)
    similarity: list[dict[str, PairResult]] = field(default_factory=list)
    """Per seed: entry id → its alignment and Eq. 5.12 result (empty for the baselines)."""
    chosen: list[str | None] = field(default_factory=list)
    """Per seed: the entry whose policy was transferred (``None``: none)."""
    stopped: bool = False
    guard: GuardDecision | None = None
    """The guard's decision, when it was asked (``run_transfer(guard=True)``)."""
    screening: Screening | None = None
    """The shortlist, when the knowledge base had more entries than ``budget.shortlist``."""
    skill_check: SkillCheck | None = None
    """The transfer period's episodes against trivial policies' (when a source was
    transferred and the period ran to its end; :mod:`.skill_check`)."""
    plans: list[TransferPlan | None] = field(default_factory=list)
    """Per seed: the (entry, map) it transferred (``None``: none)."""
    verdicts: list[Verdict] | None = None
    """Per seed: the judge's candidates, their returns and its choice (when it judged)."""
    warm_start: list[dict[str, object] | None] = field(default_factory=list)
    """Per seed: how a ``warm-start`` began its learner (actor copied or cloned; critics
    the source's or warmed up)."""
    skill_ratios: list[SkillRatio | None] = field(default_factory=list)
    """Per seed: the kept source policy's skill ratio through its maps on the target
    (``None``: nothing kept, or ``budget.skill_episodes`` = 0)."""

    @property
    def transferred(self) -> bool:
        """Whether any seed acted with a transferred policy."""
        return any(c is not None for c in self.chosen)

    def summary(self) -> dict[str, Any]:
        """JSON summary: phases, similarity rows, choices, the learning curve."""
        curve = self.trainer.curve
        return {
            "method": self.method,
            "transfer_mode": self.budget.transfer_mode,
            "budget": self.budget.to_dict(),
            "device": describe_device(resolve_device(self.budget.device)),
            "seeds": self.trainer.seeds,
            "phases": [vars(p) for p in self.phases],
            "similarity": [
                {eid: r.similarity.to_dict() for eid, r in row.items()} for row in self.similarity
            ],
            "alignment_diagnostics": [
                {eid: r.alignment.diagnostics for eid, r in row.items()} for row in self.similarity
            ],
            "chosen_entry": self.chosen,
            "transferred": self.transferred,
            "curve": {"steps": curve.steps, "mean_returns": curve.mean_returns().tolist()},
            "stopped": self.stopped,
            "guard": None if self.guard is None else vars(self.guard),
            "screening": None if self.screening is None else self.screening.to_dict(),
            "skill_check": None if self.skill_check is None else self.skill_check.to_dict(),
            "plans": [None if p is None else p.describe() for p in self.plans],
            "judge": None if self.verdicts is None else [v.to_dict() for v in self.verdicts],
            "warm_start": self.warm_start,
            "skill_ratios": [None if r is None else r.to_dict() for r in self.skill_ratios],
        }


def choose_entry(scores: dict[str, float], method: str) -> str:
    """The most similar entry (``simknot``) or the least similar (``simknot-lss``)."""
    if not scores:
        raise ValueError("no entry to choose from")
    pick = max if method == "simknot" else min
    return pick(scores, key=lambda entry_id: scores[entry_id])


@dataclass(frozen=True)
class ScoringRequest:
    """Everything needed to align and score each seed's target data against each entry."""

    entries: Sequence[KnowledgeEntry]
    datasets: list[Dataset]
    """Per seed: its ``I_preTL`` steps of data, as collected."""
    targets: list[PreparedData]
    """Per seed: its ``I_preTL`` steps of data, prepared."""
    target_models: list[Regressors]
    """Per seed: ``R̂_Y``."""
    seeds: list[int]
    reba: ReBAConfig
    budget: TransferBudget
    target_env: str | None = None
    """The target's env id, for the hand-written maps (``None``: none are looked up)."""

    def hand_written(self, entry: KnowledgeEntry, index: int) -> tuple[AffineMap, AffineMap] | None:
        """The mappings file's maps of seed ``index``'s target into ``entry`` (if any)."""
        if self.target_env is None:
            return None
        target = self.targets[index].bounds
        return self.budget.hand_written(self.target_env, entry.env_id, entry.bounds(), target)


Report = Callable[[str, int, int], None]
EntryScorer = Callable[[ScoringRequest, Report, Callable[[], bool]], list[dict[str, PairResult]]]
"""``(request, report, should_stop)`` → per seed, entry id → its alignment and score."""


def score_locally(
    request: ScoringRequest, report: Report, stop: Callable[[], bool]
) -> list[dict[str, PairResult]]:
    """Align and score every (seed, entry) pair in this process, one after the other."""
    rows: list[dict[str, PairResult]] = [{} for _ in request.seeds]
    n_pairs = len(request.seeds) * len(request.entries)
    for e_index, entry in enumerate(request.entries):
        source = entry.prepared(neighbours=request.reba.needs_neighbours)  # once per run
        source_models = entry.source_models()
        for index, seed in enumerate(request.seeds):
            report("aligning", e_index * len(request.seeds) + index, n_pairs)
            pair = PairInputs(
                source, source_models, request.targets[index], request.target_models[index],
                request.budget.similarity_actions, seed, stop,
            )  # fmt: skip
            rows[index][entry.id] = align_and_score(
                entry.id, pair, request.reba, request.budget.dynamics_map_config(),
                request.hand_written(entry, index),
            )  # fmt: skip
    return rows


@dataclass(frozen=True)
class TransferRequest:
    """What one transfer learns: a target, a knowledge base, a method and its budget."""

    task: TaskSpec
    """The target task."""
    entries: Sequence[KnowledgeEntry]
    """The knowledge base's entries (ids and data only: task names are never used)."""
    method: str
    """``simknot``, ``simknot-lss``, ``sac`` or ``sac-fbo``."""
    budget: str | dict[str, Any] | TransferBudget
    """A profile name, an override object, or a ready budget."""
    seeds: Sequence[int]
    """Target seeds, stacked in one SAC."""
    sac_config: SACConfig | None = None
    """SAC settings; evaluation cadence comes from the budget."""
    reba_config: ReBAConfig | None = None
    """ReBA settings; epochs and device come from the budget."""
    guard: bool = False
    """Learn from scratch when no entry beats the null score (``transfer.guard``)."""
    sampled: SampledStart | None = None
    """The ``sampling`` phase, already trained elsewhere on this task, budget, seeds and SAC
    settings (a lifelong sequence samples its next task ahead: ``workers.core.lifelong.ahead``);
    the run continues from it."""


@dataclass(frozen=True)
class TransferHooks:
    """How a running transfer talks to its caller; each is optional."""

    callback: Callback | None = None
    """Receives training events and ``ProgressEvent`` for every phase."""
    should_stop: Callable[[], bool] | None = None
    """Cooperative cancel, checked inside every phase."""
    score_entries: EntryScorer | None = None
    """How the (target, entry) pairs are aligned and scored; by default here, one after the
    other (``score_locally``). A service worker passes one that fans the pairs out to other
    workers."""


def run_transfer(request: TransferRequest, hooks: TransferHooks | None = None) -> TransferResult:
    """Learn the request's task with its method against its knowledge-base entries."""
    task, entries, method, budget, seeds = (
        request.task, request.entries, request.method, request.budget, request.seeds
    )  # fmt: skip
    sac_config, reba_config, guard, sampled = (
        request.sac_config, request.reba_config, request.guard, request.sampled
    )  # fmt: skip
    hooks = hooks or TransferHooks()
    callback, should_stop, score_entries = hooks.callback, hooks.should_stop, hooks.score_entries
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")
    if not isinstance(budget, TransferBudget):
        budget = budget_for(budget, task_family(task))
    resolve_device(budget.device)  # a GPU asked for and absent fails now, not after sampling
    if method == "simknot" and entries:
        budget.check_judging_fits()  # the judge's windows too, before any step
    config = budget.sac_config(sac_config)
    if sampled is None:
        trainer = SACTrainer(task, seeds, config)
    else:
        _check_sampled(sampled, task, seeds, config, budget)
        trainer = sampled.trainer
    run = _TransferRun(
        TransferResult(method, budget, trainer), budget.reba_config(reba_config),
        budget.model_config(), callback, should_stop or (lambda: False),
    )  # fmt: skip
    if sampled is None:
        run.phase("sampling", budget.sampling_steps)
    else:
        run.replay(sampled)
    plans: list[list[TransferPlan]] | None = None
    if method in ("simknot", "simknot-lss") and entries and not run.result.stopped:
        try:
            plans = _choose_sources(run, entries, score_entries or score_locally, guard)
        except StoppedError:  # cancelled while aligning: no transfer, no further phases
            run.result.stopped = True
            run.result.chosen = [None] * len(seeds)
            return run.result
    kept: list[TransferPlan | None] = (
        _judged(run, plans) if plans is not None else [None] * len(seeds)
    )
    transferring = _transfer_period(run, kept, task)
    if method == "sac-fbo" or (method != "sac" and transferring):
        run.fixed_buffer_phase(budget.fbo_updates)
    run.phase("training", budget.total_steps - trainer.num_steps)
    return run.result


def _transfer_period(run: _TransferRun, kept: list[TransferPlan | None], task: TaskSpec) -> bool:
    """The ``I_TL`` steps; ``True`` if any seed transferred.

    Where a seed kept a plan, the mode's set-up and its period, then the period's episodes
    against trivial policies'; else plain SAC.
    """
    result, trainer, budget = run.result, run.trainer, run.budget
    result.plans, result.chosen = kept, [None if p is None else p.entry.id for p in kept]
    if not any(plan is not None for plan in kept) or result.stopped:
        run.phase("training", budget.transfer_steps)
        return False
    result.skill_ratios = _skill_ratios(task, kept, budget.skill_episodes, trainer.seeds)
    guide_returns = None
    if result.verdicts is not None:
        guide_returns = [v.chosen_return for v in result.verdicts]
    period = set_up_period(budget.transfer_mode, trainer, kept, budget, run.stop, guide_returns)
    result.warm_start = period.warm_start
    run.phase("transfer", budget.transfer_steps, period.behaviour)
    trainer.guidance = None  # a warm start's pull ends with the period, annealed or not
    if not result.stopped:
        window = result.phases[-1]
        result.skill_check = check_transferred_skill(
            task, trainer.episodes, (window.start_step, window.end_step), trainer.seeds[0]
        )
    return True


def _skill_ratios(
    task: TaskSpec, kept: Sequence[TransferPlan | None], episodes: int, seeds: Sequence[int]
) -> list[SkillRatio | None]:
    """Each kept plan's skill ratio on ``task`` (where its entry records its own return)."""
    ratios: list[SkillRatio | None] = []
    for plan, seed in zip(kept, seeds, strict=True):
        own = None if plan is None else plan.entry.meta.get("final_return")
        if plan is None or own is None or episodes == 0:
            ratios.append(None)
            continue
        ratios.append(measure_skill_ratio(task, plan.guide, float(own), episodes, seed))
    return ratios


def _judged(run: _TransferRun, plans: list[list[TransferPlan]]) -> list[TransferPlan | None]:
    """Per seed, the plan it transfers: the judge's choice, or Algorithm 1's unjudged.

    ``plans`` holds each seed's candidates, best first (a single one when the run does not
    judge: ``simknot-lss``, or ``judge_candidates`` = 0).
    """
    budget = run.budget
    if run.result.method != "simknot" or budget.judge_candidates == 0:
        return [seed_plans[0] if seed_plans else None for seed_plans in plans]
    shortlisted = [seed_plans[: budget.judge_candidates] for seed_plans in plans]
    started = (run.trainer.num_steps, run.trainer.num_updates, time.perf_counter())
    verdicts = judge(
        run.trainer, shortlisted, budget.judge_steps, run.callback, run.stop,
        lambda done, total: run.report("judging", done, total),
    )  # fmt: skip
    trainer = run.trainer
    run.result.phases.append(Phase(
        "judging", started[0], trainer.num_steps, trainer.num_updates - started[1],
        time.perf_counter() - started[2],
    ))  # fmt: skip
    if verdicts is None:
        run.result.stopped = True
        return [None] * len(plans)
    run.result.verdicts = verdicts
    return [
        None if v.chosen is None else cands[v.chosen]
        for v, cands in zip(verdicts, shortlisted, strict=True)
    ]


@dataclass
class _TransferRun:
    """One run's result so far, and how its phases are trained, timed and recorded."""

    result: TransferResult
    reba: ReBAConfig
    models: ModelConfig
    callback: Callback | None
    stop: StopCheck

    @property
    def trainer(self) -> SACTrainer:
        return self.result.trainer

    @property
    def budget(self) -> TransferBudget:
        return self.result.budget

    def phase(
        self, name: str, steps: int, behaviour: BehaviourPolicy | SharedActing | None = None
    ) -> None:
        """``steps`` env steps of SAC (acting through ``behaviour`` if given), recorded."""
        if not self.result.stopped:
            self._timed(name, lambda: self.trainer.train(
                steps, behaviour=behaviour, callback=self.callback, should_stop=self.stop,
                phase=name,
            ))  # fmt: skip

    def fixed_buffer_phase(self, updates: int) -> None:
        """FBO: ``updates`` SAC updates on the replay buffer as it is, recorded."""
        if not self.result.stopped:
            self._timed("fbo", lambda: self.trainer.optimize_fixed_buffer(
                updates, callback=self.callback, should_stop=self.stop
            ))  # fmt: skip

    def replay(self, sampled: SampledStart) -> None:
        """Record a phase trained elsewhere, and hand its events to the callback."""
        if self.callback is not None:
            for event in sampled.events:
                self.callback(event)
        self.result.phases.append(sampled.phase)

    def report(self, name: str, done: int, total: int) -> None:
        """Progress of a phase that is not training (aligning, similarity, guard)."""
        if self.callback is not None:
            self.callback(ProgressEvent(name, done, total))

    def _timed(self, name: str, work: Callable[[], Any]) -> None:
        trainer = self.trainer
        start_step, start_updates, started = (
            trainer.num_steps, trainer.num_updates, time.perf_counter()
        )  # fmt: skip
        outcome = work()
        self.result.stopped = self.result.stopped or bool(getattr(outcome, "stopped", False))
        self.result.phases.append(Phase(
            name, start_step, trainer.num_steps, trainer.num_updates - start_updates,
            time.perf_counter() - started,
        ))  # fmt: skip


def _check_sampled(
    sampled: SampledStart,
    task: TaskSpec,
    seeds: Sequence[int],
    config: SACConfig,
    budget: TransferBudget,
) -> None:
    """Refuse a sampling phase of another task, seeds, SAC settings or length."""
    trainer = sampled.trainer
    theirs = (trainer.task, trainer.seeds, trainer.config, trainer.num_steps)
    ours = (task, [int(s) for s in seeds], config, budget.sampling_steps)
    if theirs != ours or sampled.phase.name != "sampling":
        raise ValueError(
            "the sampled start is not this run's sampling phase: "
            f"(task, seeds, SAC config, steps) {theirs} against {ours}"
        )


def _choose_sources(
    run: _TransferRun, entries: Sequence[KnowledgeEntry], scorer: EntryScorer, guard: bool
) -> list[list[TransferPlan]] | None:
    """Align and score each seed's data against every entry: its candidates, best first.

    Fills ``result.similarity`` and ``guard``; returns per seed the (entry, map) plans the
    judge may try (every candidate when it judges; else Algorithm 1's choice alone), or
    ``None`` when the guard fired (learn from scratch).

    Raises:
        StoppedError: ``stop`` said so (indexing, fitting, aligning or scoring).
    """
    request = _shortlisted(run, _scoring_request(run, entries))
    rows = scorer(request, run.report, run.stop)
    if run.stop():  # a scorer may end early on a stop and hand back what it had
        raise StoppedError("stopped while scoring the entries")
    if run.budget.candidate_maps():
        rows = prefer_best_maps(rows, run.budget.candidate_maps())
    result, n_seeds = run.result, len(request.seeds)
    if guard:
        run.report("guard", 0, n_seeds)
        nulls = [
            null_score(d, t, m, run.reba, run.models, run.budget.similarity_actions, seed, run.stop)
            for d, t, m, seed in zip(
                request.datasets, request.targets, request.target_models, request.seeds,
                strict=True,
            )
        ]  # fmt: skip
        result.guard = decide(rows, nulls)
    run.report("similarity", n_seeds, n_seeds)
    result.similarity.extend(rows)
    if result.guard is not None and result.guard.fired:
        return None  # learn from scratch: no source is better than none
    by_id = {entry.id: entry for entry in entries}
    judging = result.method == "simknot" and run.budget.judge_candidates > 0
    plans = []
    for row, target in zip(rows, request.targets, strict=True):
        if judging:
            plans.append(
                candidates(row, by_id, target.bounds, run.budget.candidate_maps(), result.method)
            )
            continue
        chosen = choose_entry({k: r.similarity.score for k, r in row.items()}, result.method)
        plans.append([chosen_plan(by_id[chosen], row[chosen], target.bounds)])
    return plans


def _shortlisted(run: _TransferRun, request: ScoringRequest) -> ScoringRequest:
    """``request`` with only the shortlist's entries, when there are more than it keeps."""
    k = run.budget.shortlist
    if k == 0 or len(request.entries) <= k:
        return request
    run.report("screening", 0, len(request.entries))
    screening = screen(
        request.entries, request.targets, request.target_models, request.seeds, k, run.reba,
        run.budget.similarity_actions, run.result.method == "simknot-lss", run.stop,
        lambda done, total: run.report("screening", done, total), run.budget.identity_candidate,
    )  # fmt: skip
    run.result.screening = screening
    by_id = {entry.id: entry for entry in request.entries}
    return replace(request, entries=[by_id[entry_id] for entry_id in screening.kept])


def _scoring_request(run: _TransferRun, entries: Sequence[KnowledgeEntry]) -> ScoringRequest:
    """Each seed's ``I_preTL`` data, prepared, with its target models (``R̂_Y``)."""
    trainer, budget = run.trainer, run.budget
    datasets = [trainer.dataset(i).head(budget.sampling_steps) for i in range(len(trainer.seeds))]
    index = run.reba.needs_neighbours  # only the seed-literal geometry reads Eq. 5.11's
    targets = [prepare(d, run.reba.k, index=index, should_stop=run.stop) for d in datasets]
    target_models = [
        train_target_models(t, run.models, seed, run.stop)
        for t, seed in zip(targets, trainer.seeds, strict=True)
    ]
    return ScoringRequest(
        entries, datasets, targets, target_models, list(trainer.seeds), run.reba, budget,
        trainer.task.env_id,
    )  # fmt: skip
