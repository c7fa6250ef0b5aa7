"""Plain-JSON forms of a sequence's step results (``summary.json``, the CLI's output)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

from workers.core.lifelong.ports import StepResult
from workers.core.metrics import sequence_score


def step_summary(result: StepResult) -> dict[str, Any]:
    """One step, as ``summary.json`` lists it."""
    return {
        "position": result.position,
        "kind": result.kind,
        "task": {"name": result.task.name, **result.task.spec.to_dict()},
        "similarity": result.similarity,
        "similarity_details": result.similarity_details,
        "chosen_entry": result.chosen,
        "entry_id": result.entry_id,
        "phases": result.phases,
        "metrics": result.metrics,
        "curve": {"steps": result.steps, "mean_returns_per_seed": result.curves.tolist()},
        "scratch_curve": None
        if result.scratch_curves is None
        else {
            "steps": result.scratch_steps,
            "mean_returns_per_seed": result.scratch_curves.tolist(),
        },
        "forgetting": [{**asdict(r), "change": r.change} for r in result.forgetting],
    }


def sequence_summary(results: Sequence[StepResult]) -> dict[str, Any]:
    """The sequence's Eq. 6.1 score (summed ratios), the guard's count, and its steps."""
    score, undefined = sequence_score(
        r.metrics.get("total_reward_ratio") for r in results if r.scratch_curves is not None
    )
    guarded = [r.metrics["guard"] for r in results if r.metrics.get("guard") is not None]
    return {
        "total_reward_ratio_sum": score,
        "undefined_ratios": undefined,
        "guard_fired": sum(bool(g["fired"]) for g in guarded),
        "guard_asked": len(guarded),
        "steps": [step_summary(r) for r in results],
    }
