"""A discrete step of a ``sequence`` job: Chapter 4's similarity, Q transfer and Q-learning.

The target is compared with the knowledge base's discrete entries only (a knowledge base may
hold both kinds). Curves are posted per seed with the training episode as their step; the
entry is the seed-0 Q table, uploaded as a ``policy`` artifact (``.npy``) and as the entry
bundle other workers cache.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from typing import Any

import numpy as np

from workers.core.envs import describe_env, make_env
from workers.core.knowledge import KnowledgeBase
from workers.core.lifelong import most_chosen
from workers.core.metrics import total_reward
from workers.core.tabular.budget import TabularBudget
from workers.core.tabular.qlearning import (
    CurvePoint,
    QLearner,
    curve_of,
    learn_from_scratch,
)
from workers.core.tabular.transfer import (
    Score,
    ValueSource,
    ValueTransferResult,
    run_value_transfer,
)
from workers.jobs.entries import local_entries, publish_entry, service_ids
from workers.jobs.probe import task_spec
from workers.jobs.recording import create_runs
from workers.jobs.runner import JobRun

POINTS_PER_POST = 50
"""Evaluations buffered before they are posted."""


class EpisodeCurveRecorder:
    """Posts one service run per seed; ``episode_return`` at each evaluation's episode."""

    def __init__(
        self,
        run: JobRun,
        name: str,
        seeds: list[int],
        total_episodes: int,
        config: dict[str, Any],
        progress_span: tuple[float, float],
    ) -> None:
        self.run = run
        self.run_ids = create_runs(run, name, seeds, config)
        self.total = max(total_episodes, 1)
        self.span = progress_span
        self.phase = "sampling"
        self._pending: list[CurvePoint] = []

    def __call__(self, point: CurvePoint) -> None:
        """The learner's ``on_eval``."""
        self._pending.append(point)
        if len(self._pending) >= POINTS_PER_POST:
            self.flush()
        low, high = self.span
        fraction = min(point.episode / self.total, 1.0)
        self.run.report(phase=self.phase, progress=low + (high - low) * fraction)

    def on_phase(self, phase: str) -> None:
        """The transfer's ``on_phase``."""
        self.phase = phase
        self.run.report(phase=phase)

    def flush(self) -> None:
        """Post the buffered evaluations."""
        if not self._pending:
            return
        episodes = [p.episode for p in self._pending]
        for index, run_id in enumerate(self.run_ids):
            values = [float(p.returns[index]) for p in self._pending]
            self.run.client.metrics(run_id, "episode_return", episodes, values)
        self._pending.clear()


@dataclass
class ValueStep:
    """A discrete step's outcome, in service terms."""

    result: ValueTransferResult
    similarity: dict[str, float]
    """Service entry id → the chosen score (mean I^S or I^A), averaged over the seeds."""
    value_similarity: dict[str, dict[str, float]]
    """Service entry id → both scores."""
    chosen: int | None
    run_ids: list[int]

    def curves(self) -> tuple[list[int], np.ndarray]:
        """Evaluation episodes and the mean greedy return per seed, ``(seeds, points)``."""
        episodes, returns = curve_of(self.result.learner)
        return episodes.tolist(), returns


def value_transfer(
    run: JobRun,
    task: dict[str, Any],
    knowledge_base_id: int,
    budget: TabularBudget,
    seeds: list[int],
    score: Score,
    name: str,
    progress_span: tuple[float, float],
) -> ValueStep:
    """Chapter 4's transfer against the knowledge base's discrete entries as they are now."""
    entries = local_entries(run, knowledge_base_id, kind="discrete")
    to_service = service_ids(entries)
    sources = [ValueSource(entry.id, entry.q_table()) for entry in entries.values()]
    recorder = EpisodeCurveRecorder(
        run, name, seeds, budget.episodes,
        {"method": f"value-{score}", "budget": budget.to_dict(), "task": task}, progress_span,
    )  # fmt: skip
    result = run_value_transfer(
        task_spec(task),
        sources,
        budget,
        seeds,
        score,
        on_eval=recorder,
        on_phase=recorder.on_phase,
        should_stop=run.should_stop,
    )
    recorder.flush()
    run.check()

    def mean(source_id: str, which: str) -> float:
        return float(
            np.mean([getattr(row[source_id], f"{which}_score") for row in result.similarity])
        )

    most = most_chosen(result.chosen)
    return ValueStep(
        result=result,
        similarity={str(to_service[s.id]): mean(s.id, score) for s in sources},
        value_similarity={
            str(to_service[s.id]): {"state": mean(s.id, "state"), "action": mean(s.id, "action")}
            for s in sources
        },
        chosen=None if most is None else to_service[most],
        run_ids=recorder.run_ids,
    )


def similarity_score(spec: dict[str, Any]) -> Score:
    """The job's ``discrete_similarity`` (``"state"`` unless it says ``"action"``)."""
    return "action" if spec.get("discrete_similarity") == "action" else "state"


def value_baseline(
    run: JobRun,
    task: dict[str, Any],
    budget: TabularBudget,
    seeds: list[int],
    name: str,
    progress_span: tuple[float, float],
) -> tuple[list[int], np.ndarray, list[int]]:
    """Q-learning from scratch on the same seeds: ``(episodes, curves, run ids)``."""
    recorder = EpisodeCurveRecorder(
        run, name, seeds, budget.episodes,
        {"method": "q-learning", "budget": budget.to_dict(), "task": task}, progress_span,
    )  # fmt: skip
    recorder.phase = "baseline"
    scratch = learn_from_scratch(
        task_spec(task), seeds, budget.q_learning(), recorder, run.should_stop
    )
    recorder.flush()
    run.check()
    return scratch.episodes.tolist(), scratch.curve, recorder.run_ids


def consolidate_q_table(
    run: JobRun, knowledge_base_id: int, learner: QLearner, task: dict[str, Any], key: str
) -> dict[str, Any]:
    """Store seed 0's Q table as a discrete entry (keyed by ``key``: once only)."""
    run.report(phase="consolidating")
    spec = task_spec(task)
    env = make_env(spec)
    try:
        env_info = describe_env(env)
    finally:
        env.close()
    _, curves = curve_of(learner)
    scratch = run.settings.resolved_cache_dir() / "consolidating" / key
    shutil.rmtree(scratch, ignore_errors=True)
    local = KnowledgeBase(scratch).add_q_table(
        learner.q[0],
        spec,
        env_info,
        float(curves[0, -1]),
        int(learner.env_steps[0]),
        seed=learner.seeds[0],
        extra={"service_task_id": task["id"]},
    )
    table_id = run.client.upload(
        local.directory / "q_table.npy",
        "policy",
        f"{key}:q-table",
        run.id,
        metadata={"format": "npy", "content": "Q table", "shape": list(learner.q[0].shape)},
    )
    fields = {"task_id": task["id"], "kind": "discrete", "policy_artifact_id": table_id}
    metadata = {
        "seed": learner.seeds[0],
        "n_states": local.meta["n_states"],
        "n_actions": local.meta["n_actions"],
    }
    entry = publish_entry(run, knowledge_base_id, local, key, fields, metadata)
    shutil.rmtree(scratch, ignore_errors=True)
    return entry


def curve_total_reward(steps: list[int], runs: np.ndarray) -> float:
    """Area under the mean curve."""
    return total_reward(steps, runs.mean(axis=0).tolist()) if steps else 0.0
