"""``transfer`` and ``align`` jobs.

``transfer``: SimKnoT (or a baseline) for one target against a knowledge base. ``align``: one
(target, entry) alignment and its Eq. 5.12 score.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from workers.core.dataset import Dataset
from workers.core.envs import make_env
from workers.core.envs.rewards import env_family
from workers.core.knowledge import prepare
from workers.core.lifelong import is_discrete
from workers.core.metrics import total_reward
from workers.core.sac import SACTrainer
from workers.core.tabular.budget import tabular_budget
from workers.core.transfer import TransferBudget, TransferResult, align_and_score, budget_for
from workers.core.transfer import run_transfer as run_core_transfer
from workers.core.transfer.cells import row_details
from workers.core.transfer.matrix import outcome_of
from workers.core.transfer.pairwise import train_target_models
from workers.jobs.entries import local_entries, scratch_dir, service_ids
from workers.jobs.fanout import FannedOutScoring, pack
from workers.jobs.probe import task_spec
from workers.jobs.recording import CurveRecorder
from workers.jobs.runner import JobRun
from workers.jobs.values import similarity_score, value_transfer


def resolve_budget(task: dict[str, Any], budget: Any) -> TransferBudget:
    """The budget for this task's env family (phases differ for HalfCheetah and the rest)."""
    env = make_env(task_spec(task))
    try:
        return budget_for(budget, env_family(env))
    finally:
        env.close()


@dataclass
class TransferOutcome:
    """A finished transfer, with its similarity row and choice in service ids."""

    result: TransferResult
    similarity: dict[str, float]
    """Service entry id → Eq. 5.12 score, averaged over the seeds."""
    similarity_details: dict[str, dict[str, Any]]
    """Service entry id → references, margin, diagnostics (``cells.cell_details``)."""
    chosen: int | None
    """The entry most seeds transferred from (``None``: learned from scratch)."""
    run_ids: list[int]
    total_reward: float
    """Area under the mean learning curve."""

    def curves(self) -> tuple[list[int], np.ndarray]:
        """Evaluation steps, and the mean evaluation return per seed: ``(seeds, points)``."""
        curve = self.result.trainer.curve
        return list(curve.steps), curve.mean_returns().T


def transfer_task(
    run: JobRun,
    task: dict[str, Any],
    knowledge_base_id: int | None,
    method: str,
    budget: TransferBudget,
    seeds: list[int],
    name: str,
    progress_span: tuple[float, float] = (0.0, 1.0),
    guard: bool = False,
    source_entry_id: int | None = None,
) -> TransferOutcome:
    """Run Algorithm 1 (or a baseline) against the knowledge base as it is now.

    ``source_entry_id`` forces that entry as the source (a knowledge base of one).
    """
    only = None if source_entry_id is None else {source_entry_id}
    entries = local_entries(run, knowledge_base_id, only) if knowledge_base_id else {}
    if source_entry_id is not None and source_entry_id not in entries:
        raise ValueError(
            f"entry {source_entry_id} is not a continuous entry of this knowledge base"
        )
    to_service = service_ids(entries)
    recorder = CurveRecorder(
        run,
        name,
        seeds,
        budget.total_steps,
        {"method": method, "budget": budget.to_dict(), "task": task},
        progress_span,
    )
    scorer = None
    fan_out = run.settings.fan_out and source_entry_id is None  # a forced source: align here
    if entries and fan_out and knowledge_base_id is not None:
        scorer = FannedOutScoring(run, task, knowledge_base_id, budget.to_dict(), to_service, name)
    result = run_core_transfer(
        task_spec(task),
        list(entries.values()),
        method,
        budget,
        seeds,
        callback=recorder,
        should_stop=run.should_stop,
        score_entries=scorer,
        guard=guard,
    )
    recorder.flush_episodes()
    run.check()
    scores: dict[str, list[float]] = {}
    for row in result.similarity:
        for local_id, pair in row.items():
            scores.setdefault(str(to_service[local_id]), []).append(pair.similarity.score)
    chosen = Counter(c for c in result.chosen if c is not None).most_common(1)
    curve = result.trainer.curve
    means = curve.mean_returns().mean(axis=1) if curve.steps else np.zeros(0)
    return TransferOutcome(
        result=result,
        similarity={k: float(np.mean(v)) for k, v in scores.items()},
        similarity_details=row_details(result.similarity, to_service),
        chosen=to_service[chosen[0][0]] if chosen else None,
        run_ids=recorder.run_ids,
        total_reward=total_reward(curve.steps, means.tolist()) if curve.steps else 0.0,
    )


def transfer(run: JobRun) -> dict[str, Any]:
    """A standalone transfer job (no consolidation: sequences do that)."""
    spec = run.spec
    if is_discrete(task_spec(spec["task"])):
        value = value_transfer(
            run, spec["task"], spec["knowledge_base_id"], tabular_budget(spec["budget"]),
            spec["seeds"],
            similarity_score(spec), "transfer", (0.0, 1.0),
        )  # fmt: skip
        try:
            steps, runs = value.curves()
            return {
                "similarity": value.similarity,
                "value_similarity": value.value_similarity,
                "chosen_entry_id": value.chosen,
                "run_ids": value.run_ids,
                "total_reward": total_reward(steps, runs.mean(axis=0).tolist()),
                "phases": [vars(p) for p in value.result.phases],
            }
        finally:
            value.result.learner.close()
    budget = resolve_budget(spec["task"], spec["budget"])
    outcome = transfer_task(
        run,
        spec["task"],
        spec["knowledge_base_id"],
        spec["method"],
        budget,
        spec["seeds"],
        "transfer",
        source_entry_id=spec.get("source_entry_id"),
    )
    try:
        return {
            "similarity": outcome.similarity,
            "similarity_details": outcome.similarity_details,
            "chosen_entry_id": outcome.chosen,
            "run_ids": outcome.run_ids,
            "total_reward": outcome.total_reward,
            "phases": [vars(p) for p in outcome.result.phases],
            "matrix_pair": outcome_of(outcome.result).to_dict(),
        }
    finally:
        outcome.result.trainer.close()


def _target_datasets(run: JobRun, trainer: SACTrainer | None, budget: TransferBudget) -> list[Any]:
    """Each seed's target data: the parent's (a fanned-out child) or sampled here."""
    targets = run.spec.get("targets")
    if targets:
        work = scratch_dir(run, "targets")
        return [
            Dataset.load(run.client.download(targets[str(seed)], work / f"target-{seed}.npz"))
            for seed in run.spec["seeds"]
        ]
    assert trainer is not None
    run.report(phase="sampling")
    trainer.train(budget.sampling_steps, should_stop=run.should_stop, phase="sampling")
    run.check()
    return [trainer.dataset(i).head(budget.sampling_steps) for i in range(len(trainer.seeds))]


def align(run: JobRun) -> dict[str, Any]:
    """Align each seed's target data with one entry and score the pair (Eq. 5.12).

    A child of a transfer gets the parent's data (``targets``); a standalone job samples its
    own ``I_preTL`` steps first. The alignments are uploaded for the parent to act through.
    """
    spec = run.spec
    budget = resolve_budget(spec["task"], spec["budget"])
    wanted = {spec["entry_id"]}
    source = local_entries(run, spec["knowledge_base_id"], wanted)[spec["entry_id"]]
    reba, models = budget.reba_config(), budget.model_config()
    trainer = None if spec.get("targets") else SACTrainer(task_spec(spec["task"]), spec["seeds"])
    try:
        datasets = _target_datasets(run, trainer, budget)
        run.report(phase="aligning", progress=0.1)
        source_data, source_models = source.prepared(), source.source_models()
        work = scratch_dir(run, "alignments")
        pairs = []
        for index, (seed, dataset) in enumerate(zip(spec["seeds"], datasets, strict=True)):
            target = prepare(dataset, reba.k, should_stop=run.should_stop)
            pair = align_and_score(
                source.id,
                source_data,
                source_models,
                target,
                train_target_models(target, models, seed, run.should_stop),
                reba,
                budget.similarity_actions,
                seed,
                run.should_stop,
            )
            run.check()
            folder = pair.alignment.save(work / f"seed-{seed}")
            archive = pack(folder, work / f"alignment-seed-{seed}.tar.gz")
            artifact = run.client.upload(
                archive,
                "other",
                f"job-{run.id}:alignment-{seed}",
                run.id,
                "application/gzip",
                {"format": "tar.gz", "content": "ReBA alignment", "seed": seed},
            )
            pairs.append(
                {
                    "seed": seed,
                    "similarity": pair.similarity.to_dict(),
                    "diagnostics": pair.alignment.diagnostics,
                    "alignment_artifact_id": artifact,
                }
            )
            run.report(phase="similarity", progress=(index + 1) / len(datasets))
        return {
            "entry_id": spec["entry_id"],
            "score": float(np.mean([p["similarity"]["score"] for p in pairs])),
            "pairs": pairs,
        }
    finally:
        if trainer is not None:
            trainer.close()
