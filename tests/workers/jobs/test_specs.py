"""A job's typed spec to the core's task and budget: env kwargs, families, devices, names."""

import pytest

from contract.specs import TaskRecord
from workers.jobs.specs import budget_for_task, lifelong_task, task_spec


def test_a_service_task_becomes_the_cores_spec_and_a_lifelong_step() -> None:
    record = TaskRecord(id=3, name="cheetah", env_id="HalfCheetah-v5", reward="default",
                        env_kwargs={"forward_reward_weight": 2.0}, threshold=100.0)  # fmt: skip
    spec = task_spec(record)
    assert (spec.env_id, spec.env_kwargs, spec.reward) == (
        "HalfCheetah-v5", {"forward_reward_weight": 2.0}, "default",
    )  # fmt: skip
    step = lifelong_task(record)
    assert (step.name, step.threshold, step.spec) == ("cheetah", 100.0, spec)
    assert lifelong_task(TaskRecord(id=4, env_id="Hopper-v5")).name == "Hopper-v5"


def test_the_budget_follows_the_tasks_family_and_refuses_a_device_it_lacks() -> None:
    cheetah = budget_for_task(TaskRecord(id=1, env_id="HalfCheetah-v5"), "cpu")
    hopper = budget_for_task(TaskRecord(id=2, env_id="Hopper-v5"), "cpu")
    assert cheetah.transfer_steps != hopper.transfer_steps  # HalfCheetah's phases differ
    with pytest.raises(ValueError, match="unknown budget fields: nope"):
        budget_for_task(TaskRecord(id=2, env_id="Hopper-v5"), {"profile": "cpu", "nope": 1})
    with pytest.raises(ValueError, match="cuda:99"):
        budget_for_task(
            TaskRecord(id=2, env_id="Hopper-v5"), {"profile": "cpu", "device": "cuda:99"}
        )
