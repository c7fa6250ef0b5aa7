"""``train``: SAC from scratch, optionally consolidated into a knowledge base (Table 6.1)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from workers.core.envs import describe_env
from workers.core.envs.rewards import env_family
from workers.core.sac import SACTrainer
from workers.core.transfer import budget_for
from workers.jobs.entries import consolidate, find_entry
from workers.jobs.probe import task_spec
from workers.jobs.recording import CurveRecorder
from workers.jobs.runner import JobRun


def train(run: JobRun) -> dict[str, Any]:
    """Train for ``steps`` (default: the budget's ``total_steps``) on every seed."""
    spec = run.spec
    key = f"job-{run.id}:entry"
    if spec.get("knowledge_base_id"):
        done = find_entry(run, spec["knowledge_base_id"], key)
        if done is not None:  # a redelivery after the entry was stored: nothing to redo
            return {"entry_id": done["id"], "redelivered": True}
    trainer = SACTrainer(task_spec(spec["task"]), spec["seeds"])
    try:
        budget = budget_for(spec["budget"], env_family(trainer.envs[0]))
        steps = spec.get("steps") or budget.total_steps
        trainer.config = replace(
            trainer.config, eval_every=budget.eval_every, eval_episodes=budget.eval_episodes
        )
        recorder = CurveRecorder(run, "train", spec["seeds"], steps, {"budget": budget.to_dict()})
        run.report(phase="training", progress=0.0)
        trainer.train(steps, callback=recorder, should_stop=run.should_stop, phase="training")
        recorder.flush_episodes()
        run.check()
        result: dict[str, Any] = {
            "steps": trainer.num_steps,
            "final_mean_returns": trainer.curve.mean_returns()[-1].tolist()
            if trainer.curve.steps
            else None,
            "run_ids": recorder.run_ids,
        }
        if spec.get("knowledge_base_id"):
            entry = consolidate(
                run,
                spec["knowledge_base_id"],
                trainer,
                spec["task"],
                describe_env(trainer.envs[0]),
                budget.model_config(),
                key=key,
            )
            result["entry_id"] = entry["id"]
        return result
    finally:
        trainer.close()
