"""Posting a training's learning curves and progress to the service as it runs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from workers.core.run_info import run_metadata
from workers.core.sac import EpisodeEvent, EvaluationEvent, ProgressEvent
from workers.core.sac.events import TrainingEvent
from workers.jobs.runner import JobRun

TRAINING_PHASES = ("sampling", "transfer", "training")


def create_runs(run: JobRun, name: str, seeds: Sequence[int], config: dict[str, Any]) -> list[int]:
    """One service run per seed (get or create), each recording its seed, config and versions."""
    info = run_metadata(kind=run.job["kind"], job_id=run.id, attempt=run.attempt)
    return [run.client.run(run.id, name, seed, {**config, "seed": seed}, info) for seed in seeds]


class CurveRecorder:
    """Posts one service run per seed: evaluations as they happen, episodes in batches.

    Progress goes to the job's heartbeat.

    Metric keys: ``episode_return`` (mean deterministic evaluation return, the learning
    curve), ``episode_return_std``, and ``train_episode_return`` (every training episode).
    """

    def __init__(
        self,
        run: JobRun,
        name: str,
        seeds: Sequence[int],
        total_steps: int,
        config: dict[str, Any],
        progress_span: tuple[float, float] = (0.0, 1.0),
    ) -> None:
        self.run = run
        self.run_ids = create_runs(run, name, seeds, config)
        self.total_steps = max(total_steps, 1)
        self.span = progress_span
        self._finished = 0  # env steps of the training segments already over
        self._segment: tuple[str | None, int] = (None, 0)
        self._episodes: list[list[tuple[int, float]]] = [[] for _ in seeds]

    def __call__(self, event: TrainingEvent) -> None:
        """The core's callback."""
        if isinstance(event, EvaluationEvent):
            means = event.returns.mean(axis=1)
            stds = event.returns.std(axis=1)
            for index, run_id in enumerate(self.run_ids):
                self.run.client.point(
                    run_id,
                    event.step,
                    {
                        "episode_return": float(means[index]),
                        "episode_return_std": float(stds[index]),
                    },
                )
            self.flush_episodes()
        elif isinstance(event, EpisodeEvent):
            self._episodes[event.seed_index].append((event.step, event.episode_return))
        elif isinstance(event, ProgressEvent):
            self._progress(event)

    def _progress(self, event: ProgressEvent) -> None:
        if event.phase in TRAINING_PHASES:
            phase, done = self._segment
            if phase is not None and (event.phase != phase or event.done < done):
                self._finished += done  # a new segment began
            self._segment = (event.phase, event.done)
        steps = self._finished + self._segment[1]
        low, high = self.span
        fraction = min(steps / self.total_steps, 1.0)
        self.run.report(phase=event.phase, progress=low + (high - low) * fraction)

    def flush_episodes(self) -> None:
        """Post the training episodes seen so far."""
        for run_id, episodes in zip(self.run_ids, self._episodes, strict=True):
            if episodes:
                steps = [step for step, _ in episodes]
                values = [float(value) for _, value in episodes]
                unique = dict(zip(steps, values, strict=True))  # one value per step
                self.run.client.metrics(
                    run_id, "train_episode_return", list(unique), list(unique.values())
                )
                episodes.clear()
