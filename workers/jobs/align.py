"""``align``: one (target, entry) alignment per seed and its Eq. 5.12 score.

A child of a fanned-out transfer (``workers.jobs.fanout``) gets the parent's target data; a
standalone job samples its own ``I_preTL`` steps first. The alignments are uploaded for the
parent to act through the chosen one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from contract.specs import AlignSpec
from workers.core.dataset import Dataset
from workers.core.knowledge import prepare
from workers.core.sac import SACTrainer
from workers.core.transfer import TransferBudget, align_and_score
from workers.core.transfer.pairwise import PairInputs, PairResult, train_target_models
from workers.jobs.archives import pack_folder
from workers.jobs.entries import local_entries
from workers.jobs.runner import JobRun
from workers.jobs.specs import budget_for_task, task_spec


def _target_datasets(
    run: JobRun, spec: AlignSpec, trainer: SACTrainer | None, budget: TransferBudget
) -> list[Dataset]:
    """Each seed's target data: the parent's (a fanned-out child) or sampled here."""
    if spec.targets:
        work = run.scratch("targets")
        return [
            Dataset.load(run.client.download(spec.targets[str(seed)], work / f"target-{seed}.npz"))
            for seed in spec.seeds
        ]
    assert trainer is not None
    run.report(phase="sampling")
    trainer.train(budget.sampling_steps, should_stop=run.should_stop, phase="sampling")
    run.check()
    return [trainer.dataset(i).head(budget.sampling_steps) for i in range(len(trainer.seeds))]


def _upload_alignment(run: JobRun, pair: PairResult, seed: int) -> int:
    """The seed's alignment as a ``.tar.gz`` artifact, for the parent to act through."""
    work = run.scratch("alignments")
    folder = pair.alignment.save(work / f"seed-{seed}")
    archive = pack_folder(folder, work / f"alignment-seed-{seed}.tar.gz")
    return run.client.upload(
        archive, "other", f"job-{run.id}:alignment-{seed}", run.id, "application/gzip",
        {"format": "tar.gz", "content": "ReBA alignment", "seed": seed},
    )  # fmt: skip


def align_job(run: JobRun) -> dict[str, Any]:
    """Align each seed's target data with one entry and score the pair (Eq. 5.12)."""
    spec = run.spec_as(AlignSpec)
    budget = budget_for_task(spec.task, spec.budget)
    source = local_entries(run, spec.knowledge_base_id, {spec.entry_id})[spec.entry_id]
    reba, models = budget.reba_config(), budget.model_config()
    trainer = None if spec.targets else SACTrainer(task_spec(spec.task), spec.seeds)
    try:
        datasets = _target_datasets(run, spec, trainer, budget)
        run.report(phase="aligning", progress=0.1)
        source_data = source.prepared(neighbours=reba.needs_neighbours)
        source_models = source.source_models()
        pairs: list[dict[str, Any]] = []
        for index, (seed, dataset) in enumerate(zip(spec.seeds, datasets, strict=True)):
            target = prepare(
                dataset, reba.k, index=reba.needs_neighbours, should_stop=run.should_stop
            )
            target_models = train_target_models(target, models, seed, run.should_stop)
            hand_written = budget.hand_written(
                spec.task.env_id, source.env_id, source.bounds(), target.bounds
            )
            inputs = PairInputs(
                source_data, source_models, target, target_models, budget.similarity_actions,
                seed, run.should_stop,
            )  # fmt: skip
            pair = align_and_score(
                source.id, inputs, reba, budget.dynamics_map_config(), hand_written
            )
            run.check()
            pairs.append({
                "seed": seed,
                "similarity": pair.similarity.to_dict(),
                "diagnostics": pair.alignment.diagnostics,
                "alignment_artifact_id": _upload_alignment(run, pair, seed),
            })  # fmt: skip
            run.report(phase="similarity", progress=(index + 1) / len(datasets))
        return {
            "entry_id": spec.entry_id,
            "score": float(np.mean([p["similarity"]["score"] for p in pairs])),
            "pairs": pairs,
        }
    finally:
        if trainer is not None:
            trainer.close()
