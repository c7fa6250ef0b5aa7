"""The realised-transfer matrix: does the similarity predict what transfer delivers?

For each target, Algorithm 1 runs once per knowledge-base entry with that entry forced as the
source (a knowledge base of one), and once as plain SAC, on the same seeds. Each forced run
gives, per seed, Eq. 5.12's score of its source and the area under its learning curve; Eq. 6.1
against the scratch run of the same seed is the transfer that source realised. Per target:

* ``spearman``: Spearman's ρ between the similarity row and the realised Eq. 6.1 row (mean
  over seeds); ``None`` with fewer than three sources or a constant row;
* ``chosen``: the source SimKnoT would pick (the highest mean similarity); ``best``: the one
  that realised the most; ``regret``: best realised Eq. 6.1 minus the chosen one's.

The runs of one target are independent, so a service worker runs each (target, source) pair
as a child job; ``run_matrix_pair`` is that unit, ``summarise_target`` and ``summarise_matrix``
combine their results.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import spearmanr

from workers.core.envs import TaskSpec, task_family
from workers.core.knowledge.base import KnowledgeEntry
from workers.core.metrics import total_reward
from workers.core.metrics.ratios import total_reward_ratio
from workers.core.stopping import StoppedError
from workers.core.transfer.budget import TransferBudget, budget_for
from workers.core.transfer.cells import IDENTITY_MAPPINGS
from workers.core.transfer.simknot import (
    TransferHooks,
    TransferRequest,
    TransferResult,
    run_transfer,
)

SCRATCH = "scratch"
"""The key of a target's plain-SAC run among its pairs."""


@dataclass(frozen=True)
class PairOutcome:
    """One forced-source run (or the scratch run) of one target, per seed."""

    total_rewards: list[float]
    """Area under each seed's evaluation curve (trapezoid rule over env steps)."""
    scales: list[float]
    """Each seed's largest ``|return|`` times the steps its curve spans (Eq. 6.1's near-zero
    rule, :mod:`workers.core.metrics.ratios`)."""
    similarity: list[float] | None
    """Each seed's Eq. 5.12 score of the forced source (``None`` for the scratch run)."""
    margins: list[float | None] | None = None
    """Each seed's margin over the collapse reference."""
    collapsed: list[bool] | None = None
    """Whether each seed's alignment collapsed (never where it acted through the identity)."""
    transferred_returns: list[float | None] | None = None
    """Each seed's mean return of the transferred policy's own episodes in the transfer
    period (``None`` where it ran none wholly inside; :mod:`.skill_check`)."""
    beats_trivial: list[bool | None] | None = None
    """Whether each seed's transferred policy beat the trivial policies (:mod:`.skill_check`)."""
    reference_returns: dict[str, float] | None = None
    """Each trivial policy's mean return on the target (``random``, ``constant``)."""
    mappings: list[str] | None = None
    """Which map each seed's score is of and acted through: ``"reba"``, ``"identity"``,
    ``"identity_env"`` or ``"dynamics"`` (:mod:`.candidates`)."""
    skill_ratios: list[float | None] | None = None
    """Each seed's skill ratio of the forced source through its maps (:mod:`.skill_ratio`)."""

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return dict(vars(self))

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> PairOutcome:
        """Inverse of :meth:`to_dict`."""
        return cls(**values)


def outcome_of(result: TransferResult) -> PairOutcome:
    """What a finished forced-source (or scratch) run contributes to the matrix."""
    curve = result.trainer.curve
    steps, returns = list(curve.steps), curve.mean_returns()  # (points, seeds)
    areas, scales = [], []
    for seed in range(len(result.trainer.seeds)):
        values = returns[:, seed].tolist() if steps else []
        areas.append(total_reward(steps, values) if len(steps) > 1 else 0.0)
        span = (steps[-1] - steps[0]) if len(steps) > 1 else 0.0
        scales.append(float(np.abs(values).max()) * span if values else 0.0)
    if not result.similarity:
        return PairOutcome(areas, scales, None)
    pairs = [next(iter(row.values())) for row in result.similarity]
    check = result.skill_check
    return PairOutcome(
        areas,
        scales,
        [p.similarity.score for p in pairs],
        [p.similarity.margin for p in pairs],
        [
            p.similarity.mapping == "reba" and bool(p.alignment.diagnostics.get("collapsed"))
            for p in pairs
        ],
        None if check is None else [float(np.mean(r)) if r else None for r in check.returns],
        None if check is None else list(check.beats_trivial),
        None
        if check is None
        else {name: float(np.mean(r)) for name, r in check.references.items()},
        [p.similarity.mapping for p in pairs],
        [None if r is None else r.ratio for r in result.skill_ratios],
    )


def forced_budget(budget: TransferBudget) -> TransferBudget:
    """``budget`` for a run whose source is forced: the judge does not choose (0 candidates)."""
    return dataclasses.replace(budget, judge_candidates=0)


def run_matrix_pair(
    task: TaskSpec,
    source: KnowledgeEntry | None,
    budget: TransferBudget | str | dict[str, Any],
    seeds: Sequence[int],
    should_stop: Callable[[], bool] | None = None,
) -> PairOutcome:
    """Algorithm 1 on ``task`` with ``source`` forced (``None``: plain SAC), every seed.

    A forced cell is not judged (``judge_candidates`` = 0): it measures what this source,
    through its best-scoring map, realises in the budget's transfer mode, not whether the
    judge would have refused it.

    Raises:
        StoppedError: ``should_stop`` ended the run (a part-run is no cell of the matrix).
    """
    entries = [] if source is None else [source]
    method = "sac" if source is None else "simknot"
    if not isinstance(budget, TransferBudget):
        budget = budget_for(budget, task_family(task))
    forced = forced_budget(budget)
    result = run_transfer(
        TransferRequest(task, entries, method, forced, seeds),
        TransferHooks(should_stop=should_stop),
    )
    try:
        if result.stopped:
            raise StoppedError("the transfer run was stopped")
        return outcome_of(result)
    finally:
        result.trainer.close()


def realised_transfer(pair: PairOutcome, scratch: PairOutcome) -> list[float | None]:
    """Eq. 6.1 of each seed against the scratch run of the same seed."""
    return [
        total_reward_ratio(area, base, max(scale, base_scale))
        for area, base, scale, base_scale in zip(
            pair.total_rewards, scratch.total_rewards, pair.scales, scratch.scales, strict=True
        )
    ]


def _mean_std(values: Sequence[float | None]) -> tuple[float | None, float | None]:
    defined = [v for v in values if v is not None]
    if not defined:
        return None, None
    return float(np.mean(defined)), float(np.std(defined))


def summarise_target(target: str, pairs: dict[str, PairOutcome]) -> dict[str, Any]:
    """One row of the matrix from a target's pairs (``SCRATCH`` and one per source)."""
    scratch = pairs[SCRATCH]
    sources = [name for name in pairs if name != SCRATCH]
    cells: dict[str, dict[str, Any]] = {}
    for name in sources:
        pair = pairs[name]
        assert pair.similarity is not None, f"{name}: a source pair has similarity scores"
        gains = realised_transfer(pair, scratch)
        sim_mean, sim_std = _mean_std(pair.similarity)
        gain_mean, gain_std = _mean_std(gains)
        cells[name] = {
            "similarity": sim_mean,
            "similarity_std": sim_std,
            "realised": gain_mean,
            "realised_std": gain_std,
            "realised_per_seed": gains,
            "margin": _mean_std(pair.margins or [])[0],
            "collapsed": any(pair.collapsed or []),
            "total_reward": _mean_std(pair.total_rewards)[0],
            "transferred_return": _mean_std(pair.transferred_returns or [])[0],
            "reference_returns": pair.reference_returns,
            "seeds_beating_trivial": None
            if pair.beats_trivial is None
            else sum(b is True for b in pair.beats_trivial),
            "identity_seeds": sum(m in IDENTITY_MAPPINGS for m in pair.mappings or []),
            "dynamics_seeds": sum(m == "dynamics" for m in pair.mappings or []),
            "hand_written_seeds": sum(m == "hand_written" for m in pair.mappings or []),
            "skill_ratio": _mean_std(pair.skill_ratios or [])[0],
        }
    chosen = max(sources, key=lambda s: cells[s]["similarity"]) if sources else None
    rated = [s for s in sources if cells[s]["realised"] is not None]
    best = max(rated, key=lambda s: cells[s]["realised"]) if rated else None
    regret = None
    if chosen is not None and best is not None and cells[chosen]["realised"] is not None:
        regret = float(cells[best]["realised"] - cells[chosen]["realised"])
    # The trivial reference of a regret: a source drawn uniformly from the rated ones.
    random_regret = (
        float(np.mean([cells[best]["realised"] - cells[s]["realised"] for s in rated]))
        if best is not None
        else None
    )
    return {
        "target": target,
        "cells": cells,
        "scratch_total_reward": _mean_std(scratch.total_rewards)[0],
        "spearman": _spearman(
            [cells[s]["similarity"] for s in rated], [cells[s]["realised"] for s in rated]
        ),
        "chosen": chosen,
        "best": best,
        "regret": regret,
        "random_choice_regret": random_regret,
        "random_choice_is_best": 1.0 / len(rated) if rated else None,
    }


def _spearman(similarity: list[float], realised: list[float]) -> float | None:
    if len(similarity) < 3 or len(set(similarity)) < 2 or len(set(realised)) < 2:
        return None
    rho = float(spearmanr(similarity, realised).statistic)
    return None if np.isnan(rho) else rho


def summarise_matrix(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The matrix: its rows and the mean ρ and regret over the targets that define them.

    Beside them, their trivial references: what a source drawn uniformly at random would
    score (``mean_random_choice_regret``; ``random_choice_is_best``, the number of targets
    on which it would be the best in expectation). A random ranking's ρ is 0 in expectation.
    """
    rhos = [r["spearman"] for r in rows if r["spearman"] is not None]
    regrets = [r["regret"] for r in rows if r["regret"] is not None]
    random_regrets = [
        r["random_choice_regret"] for r in rows if r["random_choice_regret"] is not None
    ]
    return {
        "rows": list(rows),
        "mean_spearman": float(np.mean(rhos)) if rhos else None,
        "mean_regret": float(np.mean(regrets)) if regrets else None,
        "mean_random_choice_regret": float(np.mean(random_regrets)) if random_regrets else None,
        "chosen_is_best": sum(r["chosen"] == r["best"] for r in rows if r["best"] is not None),
        "random_choice_is_best": float(sum(r["random_choice_is_best"] or 0.0 for r in rows)),
        "targets": len(rows),
    }


def transfer_matrix(
    targets: dict[str, TaskSpec],
    sources: dict[str, KnowledgeEntry],
    budget: str | dict[str, Any],
    seeds: Sequence[int],
    on_pair: Callable[[str, str], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> dict[str, Any]:
    """Every target against every source, here, one pair after the other.

    Args:
        targets: Label → target task.
        sources: Label → knowledge-base entry (forced, one at a time).
        budget: The transfer budget of every run.
        seeds: Target seeds (the same for every run of a target).
        on_pair: Called with (target, source or ``SCRATCH``) after each run.
        should_stop: Asked inside every run.

    Raises:
        StoppedError: ``should_stop`` said so.
    """
    rows = []
    for target, task in targets.items():
        pairs: dict[str, PairOutcome] = {}
        for name, entry in [(SCRATCH, None), *sources.items()]:
            pairs[name] = run_matrix_pair(task, entry, budget, seeds, should_stop)
            if on_pair is not None:
                on_pair(target, name)
        rows.append(summarise_target(target, pairs))
    return summarise_matrix(rows)
