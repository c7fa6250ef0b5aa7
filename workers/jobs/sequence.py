"""``sequence``: the lifelong loop of Chapter 6.

For each task in order: transfer against the knowledge base as it is now (the first task, on
an empty one, learns from scratch), optionally train the scratch baseline on the same seeds,
then consolidate the task's policy and data before the next task starts. A redelivered job
resumes after the last step that ended: each step's entry is stored under a key of its own,
so the knowledge base never gets it twice.
"""

from __future__ import annotations

from typing import Any

from workers.core.envs import describe_env
from workers.jobs.entries import consolidate, find_entry
from workers.jobs.runner import JobRun
from workers.jobs.transfer import resolve_budget, transfer_task


def total_reward_ratio(transfer: float, scratch: float) -> float | None:
    """Eq. 6.1, ``(TR_transfer - TR_scratch) / TR_scratch``.

    ``None`` when the scratch area is too close to zero for a ratio to mean anything.
    """
    if abs(scratch) < 1e-9:
        return None
    return (transfer - scratch) / abs(scratch)


def sequence(run: JobRun) -> dict[str, Any]:
    """Run every unfinished step in order."""
    spec = run.spec
    sequence_id, kb = spec["sequence_id"], spec["knowledge_base_id"]
    steps = run.client.sequence(sequence_id)["steps"]
    n = len(spec["tasks"])
    entry_ids: list[int] = []
    for position, task in enumerate(spec["tasks"]):
        run.check()
        key = f"sequence-{sequence_id}:step-{position}"
        if steps[position]["status"] == "succeeded" and steps[position]["entry_id"]:
            entry_ids.append(steps[position]["entry_id"])
            continue
        stored = find_entry(run, kb, key)
        if stored is not None:  # consolidated before a redelivery: just close the step
            run.client.update_step(sequence_id, position, status="succeeded", entry_id=stored["id"])
            entry_ids.append(stored["id"])
            continue
        run.client.update_step(
            sequence_id, position, status="running", job_id=run.id, phase="sampling"
        )
        run.report(phase="sampling")  # building the env is the first thing a step does
        budget = resolve_budget(task, spec["budget"])
        baseline = spec.get("baseline", True) and spec["method"] != "sac"
        low, high = position / n, (position + 1) / n
        middle = low + (high - low) * (0.6 if baseline else 1.0)  # the transfer, then the baseline
        outcome = transfer_task(
            run,
            task,
            kb,
            spec["method"],
            budget,
            spec["seeds"],
            f"step-{position}:transfer",
            (low, middle),
        )
        update: dict[str, Any] = {"similarity": outcome.similarity, "phase": "consolidating"}
        if outcome.chosen is not None:
            update["source_entry_id"] = outcome.chosen
        metrics: dict[str, Any] = {
            "total_reward": outcome.total_reward,
            "transferred": outcome.result.transferred,
            "phases": [vars(p) for p in outcome.result.phases],
            "transfer_run_ids": outcome.run_ids,
        }
        try:
            if baseline:
                run.report(phase="baseline")
                scratch = transfer_task(
                    run,
                    task,
                    None,
                    "sac",
                    budget,
                    spec["seeds"],
                    f"step-{position}:baseline",
                    (middle, high),
                )
                scratch.result.trainer.close()
                metrics["scratch_total_reward"] = scratch.total_reward
                metrics["baseline_run_ids"] = scratch.run_ids
                update["total_reward_ratio"] = total_reward_ratio(
                    outcome.total_reward, scratch.total_reward
                )
            run.client.update_step(sequence_id, position, **update, metrics=metrics)
            entry = consolidate(
                run,
                kb,
                outcome.result.trainer,
                task,
                describe_env(outcome.result.trainer.envs[0]),
                budget.model_config(),
                key,
            )
        finally:
            outcome.result.trainer.close()
        entry_ids.append(entry["id"])
        run.client.update_step(
            sequence_id, position, status="succeeded", phase="done", entry_id=entry["id"]
        )
    return {"steps": n, "entry_ids": entry_ids}
