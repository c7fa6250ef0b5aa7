"""``train``: learn from scratch, optionally consolidated into a knowledge base (Table 6.1).

A continuous task learns with SAC (``steps``: env steps); a discrete one with Q-learning and
the seed's scratch schedules (``steps``: episodes), and its entry is its Q table.
"""

from __future__ import annotations

import dataclasses
from dataclasses import replace
from typing import Any

from workers.core.envs import describe_env
from workers.core.envs.rewards import env_family
from workers.core.lifelong import is_discrete
from workers.core.sac import SACTrainer
from workers.core.tabular.budget import tabular_budget
from workers.core.tabular.qlearning import curve_of, linear_schedule, make_learner
from workers.core.transfer import budget_for
from workers.jobs.entries import consolidate, find_entry
from workers.jobs.probe import task_spec
from workers.jobs.recording import CurveRecorder
from workers.jobs.runner import JobRun
from workers.jobs.values import EpisodeCurveRecorder, consolidate_q_table


def train(run: JobRun) -> dict[str, Any]:
    """Train for ``steps`` (default: the budget's ``total_steps``) on every seed."""
    spec = run.spec
    key = f"job-{run.id}:entry"
    if spec.get("knowledge_base_id"):
        done = find_entry(run, spec["knowledge_base_id"], key)
        if done is not None:  # a redelivery after the entry was stored: nothing to redo
            return {"entry_id": done["id"], "redelivered": True}
    if is_discrete(task_spec(spec["task"])):
        return _train_discrete(run, key)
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


def _train_discrete(run: JobRun, key: str) -> dict[str, Any]:
    """Q-learning from zero tables; the seed-0 table consolidated if a KB is named."""
    spec = run.spec
    budget = tabular_budget(spec["budget"])
    config = dataclasses.replace(budget.q_learning(), episodes=spec.get("steps") or budget.episodes)
    learner = make_learner(task_spec(spec["task"]), spec["seeds"], config)
    try:
        recorder = EpisodeCurveRecorder(
            run, "train", spec["seeds"], config.episodes, {"budget": budget.to_dict()}, (0.0, 1.0)
        )
        recorder.phase = "training"
        run.report(phase="training", progress=0.0)
        learner.train(
            linear_schedule(*config.learning_rate, config.episodes),
            linear_schedule(*config.epsilon, config.episodes),
            recorder,
            run.should_stop,
        )
        recorder.flush()
        run.check()
        _, curves = curve_of(learner)
        result: dict[str, Any] = {
            "episodes": learner.episodes_done,
            "steps": learner.env_steps.tolist(),
            "final_mean_returns": curves[:, -1].tolist(),
            "run_ids": recorder.run_ids,
        }
        if spec.get("knowledge_base_id"):
            entry = consolidate_q_table(run, spec["knowledge_base_id"], learner, spec["task"], key)
            result["entry_id"] = entry["id"]
        return result
    finally:
        learner.close()
