"""Aligning a target with every entry in parallel: one child ``align`` job per entry.

The parent uploads each seed's target data once, creates the children (keyed, so a
redelivered parent finds the same ones), and then, while waiting, runs any child that no other
worker has taken yet: one worker still finishes alone, and each extra worker takes a share.
Each child returns its Eq. 5.12 scores and uploads its alignments; the parent loads them to
act through the chosen one (Algorithm 2).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from contract.specs import AlignSpec, TaskRecord
from workers.core.similarity.dynamics import SimilarityResult
from workers.core.transfer.pairwise import PairAlignment, PairResult
from workers.core.transfer.simknot import Report, ScoringRequest
from workers.jobs.align import align_job
from workers.jobs.archives import unpack_folder
from workers.jobs.runner import Handler, JobRun, run_job

POLL_SECONDS = 0.5


def finished_children(
    run: JobRun,
    child_ids: list[int],
    handler: Handler,
    stop: Callable[[], bool],
    describe: Callable[[int], str],
) -> Iterator[dict[str, Any]]:
    """Each child job once it succeeded, running here any that no worker took in time.

    Idle workers get ``fan_out_grace_seconds`` to take the children before the parent runs
    them itself, so one worker still finishes alone and each extra worker takes a share.
    ``stop`` is asked every ``POLL_SECONDS``; a child run here stops with the parent. A
    stopped wait just ends: the caller must check its own stop before using the results.

    Raises:
        RuntimeError: a child failed or was cancelled (``describe(child_id)`` names it).
    """
    pending = list(child_ids)
    steal_from = time.monotonic() + run.settings.fan_out_grace_seconds
    while pending and not stop():
        for child_id in list(pending):
            if stop():  # a child run here may have ended because the parent must stop
                return
            job = run.client.job(child_id)
            if job["status"] == "queued" and time.monotonic() >= steal_from:
                run_job(child_id, handler, run.settings, parent=run)  # nobody took it
                job = run.client.job(child_id)
            if job["status"] == "succeeded":
                pending.remove(child_id)
                yield job
            elif job["status"] in ("failed", "cancelled"):
                raise RuntimeError(f"{describe(child_id)} {job['status']}: {job['error']}")
        if pending:
            time.sleep(POLL_SECONDS)


class FannedOutScoring:
    """An ``EntryScorer`` (see ``workers.core.transfer.simknot``) that uses child jobs."""

    def __init__(
        self,
        run: JobRun,
        task: TaskRecord,
        knowledge_base_id: int,
        budget: Any,
        to_service: dict[str, int],
        label: str,
    ) -> None:
        self.run = run
        self.task = task
        self.knowledge_base_id = knowledge_base_id
        self.budget = budget
        self.to_service = to_service
        self.label = label

    def __call__(
        self, request: ScoringRequest, report: Report, stop: Callable[[], bool]
    ) -> list[dict[str, PairResult]]:
        """Create the children, help run them, and collect their results per seed."""
        run, work = self.run, self.run.scratch(self.label)
        targets = {}
        for seed, dataset in zip(request.seeds, request.datasets, strict=True):
            path = dataset.save(work / f"target-seed-{seed}.npz")
            targets[str(seed)] = run.client.upload(
                path, "dataset", f"job-{run.id}:{self.label}:target-{seed}", run.id
            )
        children: dict[int, str] = {}
        for entry in request.entries:
            service_id = self.to_service[entry.id]
            child_spec = AlignSpec(
                task=self.task, task_id=self.task.id, knowledge_base_id=self.knowledge_base_id,
                entry_id=service_id, budget=self.budget, seeds=request.seeds, targets=targets,
            )  # fmt: skip
            child = run.client.create_child(
                "align", run.id, child_spec.model_dump(mode="json"), self.task.id,
                f"job-{run.id}:{self.label}:align-{service_id}",
            )  # fmt: skip
            children[child["id"]] = entry.id
        rows: list[dict[str, PairResult]] = [{} for _ in request.seeds]
        for done, job in enumerate(
            finished_children(
                run, list(children), align_job, stop,
                lambda c: f"alignment job {c} (entry {self.to_service[children[c]]})",
            ),
            start=1,
        ):  # fmt: skip
            self._collect(job, children[job["id"]], request.seeds, rows, work)
            report("aligning", done, len(children))
        return rows

    def _collect(
        self,
        job: dict[str, Any],
        local_id: str,
        seeds: list[int],
        rows: list[dict[str, PairResult]],
        work: Path,
    ) -> None:
        by_seed = {pair["seed"]: pair for pair in job["result"]["pairs"]}
        for index, seed in enumerate(seeds):
            pair = by_seed[seed]
            archive = self.run.client.download(
                pair["alignment_artifact_id"], work / f"alignment-{job['id']}-{seed}.tar.gz"
            )
            folder = unpack_folder(archive, work / f"alignment-{job['id']}-{seed}")
            alignment = PairAlignment.load(folder)
            alignment.diagnostics = pair.get("diagnostics", {})
            rows[index][local_id] = PairResult(
                local_id, SimilarityResult.from_dict(pair["similarity"]), alignment
            )
