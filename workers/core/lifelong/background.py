"""Scratch baselines trained in a second process while the steps' transfer runs train.

A baseline needs nothing from its step (the same task and seeds, SAC from scratch), nor from
any other step, so on a machine with a spare core it trains beside the transfer runs and a
step costs the longer of the two trainings instead of their sum. The child
(``workers.core.lifelong.baseline_process``, a fresh interpreter: ``workers.core.child_process``)
runs exactly what :func:`workers.core.transfer.run_transfer` runs here for ``method="sac"``,
with one torch thread, so its curves are the ones a baseline trained here would have.

A :class:`BaselineLane` is one such child given several baselines at once: it trains them
one after another, in the order given, so a sequence can hand it every step's baseline at
its start and the lane trains the next ones on whatever core the running step leaves free
(e.g. the whole first step, whose baseline is its transfer run). A lane given a ``share``
folder starts each baseline from its step's sampling phase when the step's sampling ahead
published it there first (``workers.core.lifelong.shared_sampling``). A
:class:`BaselineInBackground` is a lane of one baseline.

Nothing is handed to another thread: the caller drains the child's replies
(:meth:`LaneJob.pump`) from its own loop, e.g. from the transfer run's callback; each
baseline's events wait in this process until its step pumps them to its recorder.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from workers.core.child_process import ChildProcess
from workers.core.envs import TaskSpec
from workers.core.sac.events import Callback, ProgressEvent, TrainingEvent
from workers.core.stopping import StoppedError
from workers.core.transfer.budget import TransferBudget

PUMP_EVERY_SECONDS = 0.5
"""How often :meth:`LaneJob.pump` really reads the pipe (it is called often)."""
CHILD_MODULE = "workers.core.lifelong.baseline_process"

BaselineJob = tuple[TaskSpec, TransferBudget, tuple[int, ...]]
"""What one baseline is trained from: task, budget, seeds."""


class BaselineLane:
    """SAC from scratch for each of ``jobs``, one after another in one child process.

    Use it as a context manager (or call :meth:`close`): the process never outlives it.

    Args:
        jobs: The baselines, in the order they are trained.
        share: Where the sequence publishes its steps' sampling phases (``None``: each
            baseline trains its own).
    """

    def __init__(self, jobs: Sequence[BaselineJob], share: Path | None = None) -> None:
        self.child = ChildProcess(CHILD_MODULE)
        shared = None if share is None else str(share)
        for spec, budget, seeds in jobs:
            self.child.send("train", (spec, budget, tuple(seeds), shared))
        self.events: list[list[TrainingEvent]] = [[] for _ in jobs]
        """Per job: events read from the pipe and not yet handed to a recorder."""
        self.results: list[tuple[list[int], np.ndarray] | None] = [None] * len(jobs)
        self.sampling_shared = [False] * len(jobs)
        """Per job: whether it continued from its step's published sampling phase."""
        self.current = 0
        """The job whose replies arrive now (the child trains them in order)."""
        self.stopped = False
        self.failure: str | None = None
        self._last_read = 0.0

    def __enter__(self) -> BaselineLane:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def job(self, index: int) -> LaneJob:
        """The handle of job ``index`` (closing it leaves the lane running)."""
        return LaneJob(self, index)

    def read(self, force: bool = False) -> None:
        """Sort the replies that arrived by job (at most every ``PUMP_EVERY_SECONDS``)."""
        now = time.monotonic()
        if not force and now - self._last_read < PUMP_EVERY_SECONDS:
            return
        self._last_read = now
        for kind, payload in self.child.replies():
            if kind == "event":
                self.events[self.current].append(payload)
            elif kind == "sampling-shared":
                self.sampling_shared[self.current] = True
            elif kind == "done":
                self.results[self.current] = payload
                self.current += 1
            elif kind == "stopped":
                self.stopped = True
            else:
                self.failure = str(payload)

    def raise_if_ended(self) -> None:
        """Raise if the process can send no more results."""
        if self.failure is not None:
            raise RuntimeError(f"the baseline's training failed:\n{self.failure}")
        if self.stopped:
            raise StoppedError("the baseline's process was stopped")
        if self.child.ended or self.child.fd is None:
            code = self.child.close()
            raise RuntimeError(f"the baseline's process ended (exit code {code}) without a result")

    def close(self) -> None:
        """Stop the process (if it still runs) and wait for it to end (twice is harmless)."""
        self.child.close()


class LaneJob:
    """One baseline of a lane: its events pumped, its result waited for."""

    def __init__(self, lane: BaselineLane, index: int) -> None:
        self.lane, self.index = lane, index

    def pump(self, recorder: Callback, progress: bool = False, force: bool = False) -> None:
        """Hand this baseline's events so far to ``recorder``.

        ``ProgressEvent`` only if ``progress`` (else they are dropped). Reads the pipe at
        most every ``PUMP_EVERY_SECONDS`` unless ``force``.
        """
        self.lane.read(force)
        events, self.lane.events[self.index] = self.lane.events[self.index], []
        for event in events:
            if progress or not isinstance(event, ProgressEvent):
                recorder(event)

    def wait(
        self, recorder: Callback, should_stop: Callable[[], bool] | None = None
    ) -> tuple[list[int], np.ndarray]:
        """The baseline's ``(steps, curves)``, pumping its events (progress too) until then.

        Raises:
            StoppedError: ``should_stop`` said so, or the process stopped before the end.
            RuntimeError: the training failed in the process (its traceback is the message).
        """
        lane = self.lane
        while True:
            self.pump(recorder, progress=True, force=True)
            result = lane.results[self.index]
            if result is not None:
                return result
            if should_stop is not None and should_stop():
                self.close()
                raise StoppedError("the baseline was stopped")
            lane.raise_if_ended()
            if lane.child.fd is not None:
                select.select([lane.child.fd], [], [], PUMP_EVERY_SECONDS)

    @property
    def sampling_shared(self) -> bool:
        """Whether it continued from its step's published sampling phase (so far)."""
        return self.lane.sampling_shared[self.index]

    def close(self) -> None:
        """This baseline is no longer needed (the lane goes on with the others)."""


class BaselineInBackground(LaneJob):
    """SAC from scratch on ``seeds`` in a second process of its own: a lane of one.

    Use it as a context manager (or call :meth:`close`): the process never outlives it.
    """

    def __init__(self, spec: TaskSpec, budget: TransferBudget, seeds: tuple[int, ...]) -> None:
        super().__init__(BaselineLane([(spec, budget, tuple(seeds))]), 0)

    @property
    def child(self) -> ChildProcess:
        """The process."""
        return self.lane.child

    def __enter__(self) -> BaselineInBackground:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the process (if it still runs) and wait for it to end (twice is harmless)."""
        self.lane.close()
