"""``probe``: build a task's env once and report its spaces."""

from __future__ import annotations

from typing import Any

from contract.specs import ProbeSpec
from workers.core.envs import probe_task
from workers.jobs.runner import JobRun
from workers.jobs.specs import task_spec


def probe_job(run: JobRun) -> dict[str, Any]:
    """The spaces and episode limit (a failure marks the task invalid)."""
    run.report(phase="probing")
    return probe_task(task_spec(run.spec_as(ProbeSpec).task)).to_dict()
