"""``probe``: build a task's env once and report its spaces."""

from __future__ import annotations

from typing import Any

from workers.core.envs import TaskSpec, probe_task
from workers.jobs.runner import JobRun


def task_spec(task: dict[str, Any]) -> TaskSpec:
    """The core's spec of a service task."""
    return TaskSpec.from_dict(task)


def probe(run: JobRun) -> dict[str, Any]:
    """The spaces and episode limit (a failure marks the task invalid)."""
    run.report(phase="probing")
    return probe_task(task_spec(run.spec["task"])).to_dict()
