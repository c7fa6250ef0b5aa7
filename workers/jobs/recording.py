"""Posting a training's learning curves and progress to the service as it runs.

Metrics leave from a thread of their own (:class:`MetricsSender`): training never waits for
an HTTP round trip. ``close`` sends what is left and raises the first failure.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Sequence
from typing import Any

from workers.client import METRIC_CHUNK
from workers.core.run_info import run_metadata
from workers.core.sac import EpisodeEvent, EvaluationEvent, ProgressEvent
from workers.core.sac.events import TrainingEvent
from workers.core.tabular.qlearning import CurvePoint
from workers.jobs.runner import JobRun

TRAINING_PHASES = ("sampling", "transfer", "training")


def create_runs(run: JobRun, name: str, seeds: Sequence[int], config: dict[str, Any]) -> list[int]:
    """One service run per seed (get or create), each recording its seed, config and versions."""
    info = run_metadata(kind=run.job["kind"], job_id=run.id, attempt=run.attempt)
    return [run.client.run(run.id, name, seed, {**config, "seed": seed}, info) for seed in seeds]


def series(key: str, steps: list[int], values: list[float]) -> dict[str, Any]:
    """One metric series as the service takes it."""
    return {"key": key, "steps": steps, "values": values}


class MetricsSender:
    """Posts metric series in order from a background thread."""

    def __init__(self, run: JobRun) -> None:
        self.client = run.client
        self._queue: queue.Queue[tuple[int, list[dict[str, Any]]] | None] = queue.Queue()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._send, name=f"metrics-{run.id}", daemon=True)
        self._thread.start()

    def post(self, run_id: int, series: list[dict[str, Any]]) -> None:
        """Queue ``[{"key", "steps", "values"}, ...]`` for ``run_id``; raise an earlier failure."""
        if self._error is not None:
            raise RuntimeError(f"posting metrics failed: {self._error}") from self._error
        self._queue.put((run_id, series))

    def close(self) -> None:
        """Send everything queued, stop the thread, and raise the first failure if any."""
        self._queue.put(None)
        self._thread.join()
        if self._error is not None:
            raise RuntimeError(f"posting metrics failed: {self._error}") from self._error

    def _send(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._error is None:
                try:
                    run_id, batch = item
                    if sum(len(one["steps"]) for one in batch) <= METRIC_CHUNK:
                        path = f"/worker/runs/{run_id}/metrics"
                        self.client.request("POST", path, json={"series": batch})
                    else:  # chunked by the client
                        for one in batch:
                            self.client.metrics(run_id, one["key"], one["steps"], one["values"])
                except Exception as exc:  # raised on the training thread by post/close
                    self._error = exc


EPISODE_POINTS_PER_POST = 50
"""Q-learning evaluations buffered before they are posted."""


class CurveRecorder:
    """Posts one service run per seed: evaluations as they happen, episodes in batches.

    Progress goes to the job's heartbeat. SAC trainings send their events (``__call__``);
    Q-learning sends its evaluations (``on_eval``), with the training episode as the step.

    Metric keys: ``episode_return`` (mean deterministic evaluation return, the learning
    curve), ``episode_return_std`` (SAC), and ``train_episode_return`` (every SAC training
    episode).
    """

    def __init__(
        self,
        run: JobRun,
        name: str,
        seeds: Sequence[int],
        total: int,
        config: dict[str, Any],
        progress_span: tuple[float, float] = (0.0, 1.0),
        phase: str = "sampling",
    ) -> None:
        self.run = run
        self.run_ids = create_runs(run, name, seeds, config)
        self.total = max(total, 1)
        self.span = progress_span
        self.phase = phase
        self._sender = MetricsSender(run)
        self._finished = 0  # env steps of the training segments already over
        self._segment: tuple[str | None, int] = (None, 0)
        self._episodes: list[list[tuple[int, float]]] = [[] for _ in seeds]
        self._evaluations: list[CurvePoint] = []

    def __call__(self, event: TrainingEvent) -> None:
        """The SAC trainer's callback."""
        if isinstance(event, EvaluationEvent):
            means, stds = event.returns.mean(axis=1), event.returns.std(axis=1)
            for index, run_id in enumerate(self.run_ids):
                self._sender.post(run_id, [
                    series("episode_return", [event.step], [float(means[index])]),
                    series("episode_return_std", [event.step], [float(stds[index])]),
                ])  # fmt: skip
            self.flush_episodes()
        elif isinstance(event, EpisodeEvent):
            self._episodes[event.seed_index].append((event.step, event.episode_return))
        elif isinstance(event, ProgressEvent):
            self._progress(event)

    def on_eval(self, point: CurvePoint) -> None:
        """A Q-learning evaluation (buffered, ``EPISODE_POINTS_PER_POST`` at a time)."""
        self._evaluations.append(point)
        if len(self._evaluations) >= EPISODE_POINTS_PER_POST:
            self._flush_evaluations()
        self._report(self.phase, point.episode)

    def on_phase(self, phase: str) -> None:
        """A discrete transfer entered ``phase``."""
        self.phase = phase
        self.run.report(phase=phase)

    def close(self) -> None:
        """Send what is buffered and wait until it is posted."""
        self.flush_episodes()
        self._flush_evaluations()
        self._sender.close()

    def __enter__(self) -> CurveRecorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        """``close``, however the training ended (the sender's thread never outlives it)."""
        self.close()

    def _progress(self, event: ProgressEvent) -> None:
        if event.phase in TRAINING_PHASES:
            phase, done = self._segment
            if phase is not None and (event.phase != phase or event.done < done):
                self._finished += done  # a new segment began
            self._segment = (event.phase, event.done)
        self._report(event.phase, self._finished + self._segment[1])

    def _report(self, phase: str, done: int) -> None:
        low, high = self.span
        fraction = min(done / self.total, 1.0)
        self.run.report(phase=phase, progress=low + (high - low) * fraction)

    def flush_episodes(self) -> None:
        """Queue the SAC training episodes seen so far."""
        for run_id, episodes in zip(self.run_ids, self._episodes, strict=True):
            if episodes:
                unique = {step: float(value) for step, value in episodes}  # one value per step
                self._sender.post(
                    run_id, [series("train_episode_return", list(unique), list(unique.values()))]
                )
                episodes.clear()

    def _flush_evaluations(self) -> None:
        if not self._evaluations:
            return
        episodes = [p.episode for p in self._evaluations]
        for index, run_id in enumerate(self.run_ids):
            values = [float(p.returns[index]) for p in self._evaluations]
            self._sender.post(
                run_id, [{"key": "episode_return", "steps": episodes, "values": values}]
            )
        self._evaluations.clear()
