"""Tasks as workers see them: the spec a job carries, and what a probe's result does."""

from __future__ import annotations

from typing import Any

from service.db.models import Task


def classify(observation: dict[str, Any], action: dict[str, Any]) -> str:
    """The task's kind, from its spaces.

    ``continuous`` (box actions), ``discrete`` (discrete states and actions), else ``hybrid``
    (e.g. box states with discrete actions, which need discretising).
    """
    if action.get("kind") == "box":
        return "continuous"
    if action.get("kind") == "discrete" and observation.get("kind") == "discrete":
        return "discrete"
    return "hybrid"


def apply_probe(task: Task, result: dict[str, Any]) -> None:
    """Store a probe's spaces on the task and mark it ``ready``."""
    observation = result.get("observation_space") or {}
    action = result.get("action_space") or {}
    task.spaces = {
        "observation_space": observation,
        "action_space": action,
        "max_episode_steps": result.get("max_episode_steps"),
    }
    task.kind = classify(observation, action)
    task.status = "ready"
    task.error = None


def task_record(task: Task) -> dict[str, Any]:
    """The task as job specs carry it (``contract.specs.TaskRecord``)."""
    return {
        "id": task.id,
        "name": task.name,
        "env_id": task.env_id,
        "env_kwargs": task.env_kwargs,
        "reward": task.reward,
        "threshold": task.threshold,
        "discretize": task.discretize,
    }
