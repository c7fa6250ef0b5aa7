"""The ``sequence`` job's baseline store: scratch baselines kept by the service.

A step that trains its baseline keeps it under its key (``PUT /worker/baselines/{key}``) with
where it came from: the job, the sequence and step, and the service runs that hold its curves.
A later step with the same key, in any sequence, reuses it instead of training again and
points its ``baseline_run_ids`` at those runs.
"""

from __future__ import annotations

from collections.abc import Callable

from contract.baselines import BaselineCreate
from workers.core.lifelong.baseline import StoredBaseline
from workers.jobs.runner import JobRun


class ServiceBaselines:
    """A ``BaselineStore`` (``workers.core.lifelong.baseline``) over the service's API."""

    def __init__(
        self, run: JobRun, sequence_id: int, run_ids: Callable[[int, str], list[int]]
    ) -> None:
        """``run_ids(position, role)``: the service runs of that step's training."""
        self.run = run
        self.sequence_id = sequence_id
        self.run_ids = run_ids

    def find(self, key: str) -> StoredBaseline | None:
        """The stored baseline of ``key``, if the service has one."""
        body = self.run.client.baseline(key)
        return None if body is None else StoredBaseline.from_dict(body)

    def keep(self, baseline: StoredBaseline) -> None:
        """Store ``baseline`` with this job, sequence and the runs of its curves."""
        position, role = baseline.origin.get("position"), baseline.origin.get("role")
        runs = self.run_ids(position, role) if isinstance(position, int) and role else []
        origin = {**baseline.origin, "job_id": self.run.id, "sequence_id": self.sequence_id,
                  "run_ids": runs}  # fmt: skip
        body = BaselineCreate(
            inputs=baseline.inputs, steps=baseline.steps, curves=baseline.curves.tolist(),
            origin=origin,
        )  # fmt: skip
        self.run.client.keep_baseline(baseline.key, body)
