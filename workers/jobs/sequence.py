"""``sequence``: the lifelong loop of Chapter 6.

For each task in order: transfer against the knowledge base as it is now (the first task, on
an empty one, learns from scratch), optionally train the scratch baseline on the same seeds,
then consolidate the task's policy and data before the next task starts. A redelivered job
resumes after the last step that ended: each step's entry is stored under a key of its own,
so the knowledge base never gets it twice.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from workers.core.envs import describe_env
from workers.core.knowledge.forgetting import check_forgetting
from workers.core.lifelong import is_discrete, scratch_metrics
from workers.core.metrics import sequence_score
from workers.core.tabular.budget import tabular_budget
from workers.jobs.entries import (
    consolidate,
    find_entry,
    local_entries,
    scratch_dir,
    service_ids,
)
from workers.jobs.probe import task_spec
from workers.jobs.runner import JobRun
from workers.jobs.transfer import TransferOutcome, resolve_budget, transfer_task
from workers.jobs.values import (
    consolidate_q_table,
    curve_total_reward,
    similarity_score,
    value_baseline,
    value_transfer,
)
from workers.reports.figures import learning_curves, ratio_bars, similarity_heatmap


def step_metrics(
    transfer: TransferOutcome, scratch: TransferOutcome, threshold: Any
) -> dict[str, Any]:
    """SPEC §2's metrics of a step's transfer against its scratch baseline (same seeds)."""
    steps, runs = transfer.curves()
    scratch_steps, scratch_runs = scratch.curves()
    return scratch_metrics(steps, runs, scratch_steps, scratch_runs, threshold)


def forgetting(
    run: JobRun, knowledge_base_id: int, episodes: int, seed: int
) -> list[dict[str, Any]]:
    """``P_i(T_j)`` of every entry now, next to the return stored with it (SPEC §1)."""
    run.report(phase="evaluating")
    entries = local_entries(run, knowledge_base_id, kind=None)
    to_service = service_ids(entries)
    return [
        {
            "entry_id": to_service[record.entry_id],
            "stored_return": record.stored_return,
            "current_return": record.current_return,
            "change": record.change,
        }
        for record in check_forgetting(list(entries.values()), episodes, seed, run.should_stop)
    ]


@dataclass
class StepCurves:
    """What a step's curve figure shows."""

    steps: list[int]
    curves: dict[str, np.ndarray]
    """Label → mean evaluation return per seed, ``(seeds, points)``."""
    phases: list[tuple[str, int]]
    x_label: str = "environment steps"


def publish_figures(
    run: JobRun, sequence_id: int, position: int, task: dict[str, Any], shown: StepCurves
) -> None:
    """Render the step's curves, and the sequence's heatmap and Eq. 6.1 bars so far.

    They are uploaded as ``figure`` artifacts; the API serves the newest of each name.
    """
    work = scratch_dir(run, f"figures-{position}")
    paths = {
        f"curves-{position}": learning_curves(
            shown.steps,
            shown.curves,
            work / f"curves-{position}.png",
            f"{position}: {task['name']}",
            shown.phases,
            shown.x_label,
        )
    }
    sequence = run.client.sequence(sequence_id)
    done = [s for s in sequence["steps"] if s["position"] <= position]
    labels = [f"{s['position']}: task {s['task_id']}" for s in done]
    columns = sorted({int(k) for s in done for k in s["similarity"]})
    paths["similarity"] = similarity_heatmap(
        labels,
        [f"entry {c}" for c in columns],
        [[s["similarity"].get(str(c)) for c in columns] for s in done],
        work / "similarity.png",
        f"sequence {sequence_id}: similarity",
    )
    paths["ratios"] = ratio_bars(
        labels, [s["total_reward_ratio"] for s in done], work / "ratios.png"
    )
    for name, path in paths.items():
        run.client.upload(
            path,
            "figure",
            f"sequence-{sequence_id}:figure-{name}:after-{position}",
            run.id,
            "image/png",
            {"figure": name, "sequence_id": sequence_id, "after_step": position},
        )


@dataclass
class StepOutcome:
    """What a step hands back to the loop once its entry is stored."""

    entry: dict[str, Any]
    metrics: dict[str, Any]
    ratio: float | None
    eval_episodes: int
    shown: StepCurves


def continuous_step(
    run: JobRun, position: int, task: dict[str, Any], key: str, span: tuple[float, float]
) -> StepOutcome:
    """SimKnoT (or a baseline method) and its SAC baseline; the policy and data stored."""
    spec = run.spec
    sequence_id, kb = spec["sequence_id"], spec["knowledge_base_id"]
    budget = resolve_budget(task, spec["budget"])
    baseline = spec.get("baseline", True) and spec["method"] != "sac"
    low, high = span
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
        guard=bool(spec.get("guard", False)),
    )
    update: dict[str, Any] = {
        "similarity": outcome.similarity,
        "similarity_details": outcome.similarity_details,
        "phase": "consolidating",
    }
    if outcome.chosen is not None:
        update["source_entry_id"] = outcome.chosen
    metrics: dict[str, Any] = {
        "total_reward": outcome.total_reward,
        "transferred": outcome.result.transferred,
        "phases": [vars(p) for p in outcome.result.phases],
        "transfer_run_ids": outcome.run_ids,
        "guard": None if outcome.result.guard is None else vars(outcome.result.guard),
    }
    steps, runs = outcome.curves()
    shown = StepCurves(
        steps, {spec["method"]: runs}, [(p.name, p.start_step) for p in outcome.result.phases]
    )
    ratio = None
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
            metrics.update(step_metrics(outcome, scratch, task.get("threshold")))
            metrics["baseline_run_ids"] = scratch.run_ids
            update["total_reward_ratio"] = ratio = metrics["total_reward_ratio"]
            shown.curves["scratch (sac)"] = scratch.curves()[1]
        run.client.update_step(sequence_id, position, **update, metrics=metrics)
        entry = consolidate(
            run,
            kb,
            outcome.result.trainer,
            task,
            describe_env(outcome.result.trainer.envs[0]),
            budget.model_config(),
            key,
            {
                "transferred_from": outcome.chosen,
                "alignment": outcome.similarity_details.get(str(outcome.chosen)),
            },
        )
    finally:
        outcome.result.trainer.close()
    return StepOutcome(entry, metrics, ratio, budget.eval_episodes, shown)


def discrete_step(
    run: JobRun, position: int, task: dict[str, Any], key: str, span: tuple[float, float]
) -> StepOutcome:
    """Chapter 4's transfer and its Q-learning baseline; the Q table stored."""
    spec = run.spec
    sequence_id, kb = spec["sequence_id"], spec["knowledge_base_id"]
    budget = tabular_budget(spec["budget"])
    score = similarity_score(spec)
    baseline = bool(spec.get("baseline", True))
    low, high = span
    middle = low + (high - low) * (0.5 if baseline else 1.0)
    name = f"step-{position}:transfer"
    outcome = value_transfer(run, task, kb, budget, spec["seeds"], score, name, (low, middle))
    learner = outcome.result.learner
    try:
        update: dict[str, Any] = {"similarity": outcome.similarity, "phase": "consolidating"}
        if outcome.chosen is not None:
            update["source_entry_id"] = outcome.chosen
        steps, runs = outcome.curves()
        metrics: dict[str, Any] = {
            "total_reward": curve_total_reward(steps, runs),
            "transferred": outcome.result.transferred,
            "phases": [vars(p) for p in outcome.result.phases],
            "transfer_run_ids": outcome.run_ids,
            "guard": None,  # the guard is a continuous-task option
            "similarity_score": score,
            "value_similarity": outcome.value_similarity,
        }
        phases = [(p.name, p.start_episode) for p in outcome.result.phases]
        shown = StepCurves(steps, {f"value transfer (I^{score[0].upper()})": runs}, phases,
                           "training episodes")  # fmt: skip
        ratio = None
        if baseline:
            name = f"step-{position}:baseline"
            scratch_steps, scratch_runs, run_ids = value_baseline(
                run, task, budget, spec["seeds"], name, (middle, high)
            )
            metrics.update(
                scratch_metrics(steps, runs, scratch_steps, scratch_runs, task.get("threshold"))
            )
            metrics["baseline_run_ids"] = run_ids
            update["total_reward_ratio"] = ratio = metrics["total_reward_ratio"]
            shown.curves["scratch (Q-learning)"] = scratch_runs
        run.client.update_step(sequence_id, position, **update, metrics=metrics)
        entry = consolidate_q_table(run, kb, learner, task, key)
    finally:
        learner.close()
    return StepOutcome(entry, metrics, ratio, budget.eval_episodes, shown)


def sequence(run: JobRun) -> dict[str, Any]:
    """Run every unfinished step in order."""
    spec = run.spec
    sequence_id, kb = spec["sequence_id"], spec["knowledge_base_id"]
    steps = run.client.sequence(sequence_id)["steps"]
    n = len(spec["tasks"])
    entry_ids: list[int] = []
    ratios: list[float | None] = []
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
        span = (position / n, (position + 1) / n)
        kind_step = discrete_step if is_discrete(task_spec(task)) else continuous_step
        outcome = kind_step(run, position, task, key, span)
        if "total_reward_ratio" in outcome.metrics:
            ratios.append(outcome.ratio)
        entry_ids.append(outcome.entry["id"])
        outcome.metrics["forgetting"] = forgetting(run, kb, outcome.eval_episodes, spec["seeds"][0])
        run.check()
        publish_figures(run, sequence_id, position, task, outcome.shown)
        run.client.update_step(
            sequence_id,
            position,
            status="succeeded",
            phase="done",
            entry_id=outcome.entry["id"],
            metrics=outcome.metrics,
        )
    score, undefined = sequence_score(ratios)
    return {
        "steps": n,
        "entry_ids": entry_ids,
        "total_reward_ratio_sum": score,  # over the steps this delivery ran
        "undefined_ratios": undefined,
    }
