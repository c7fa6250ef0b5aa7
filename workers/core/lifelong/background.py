"""A scratch baseline trained in a second process while the step's transfer run trains.

The baseline needs nothing from the transfer run (the same task and seeds, SAC from scratch),
so on a machine with a spare core the two run side by side and a step costs the longer of the
two trainings instead of their sum. The child (``workers.core.lifelong.baseline_process``, a
fresh interpreter: ``workers.core.child_process``) runs exactly what
:func:`workers.core.transfer.run_transfer` runs here for ``method="sac"``, with one torch
thread, so its curves are the ones a baseline trained here would have.

Nothing is handed to another thread: the caller drains the child's replies
(:meth:`BaselineInBackground.pump`) from its own loop, e.g. from the transfer run's callback,
and the events reach the baseline's recorder there.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from workers.core.child_process import ChildProcess
from workers.core.envs import TaskSpec
from workers.core.sac.events import Callback, ProgressEvent, TrainingEvent
from workers.core.stopping import StoppedError
from workers.core.transfer.budget import TransferBudget

PUMP_EVERY_SECONDS = 0.5
"""How often :meth:`BaselineInBackground.pump` really reads the pipe (it is called often)."""
CHILD_MODULE = "workers.core.lifelong.baseline_process"


class BaselineInBackground:
    """SAC from scratch on ``seeds`` in a second process; its events pumped on request.

    Use it as a context manager (or call :meth:`close`): the process never outlives it.
    """

    def __init__(self, spec: TaskSpec, budget: TransferBudget, seeds: tuple[int, ...]) -> None:
        self.child = ChildProcess(CHILD_MODULE)
        self.child.send("train", (spec, budget, tuple(seeds)))
        self._result: tuple[list[int], np.ndarray] | None = None
        self._failure: str | None = None
        self._stopped = False
        self._last_pump = 0.0

    def __enter__(self) -> BaselineInBackground:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def pump(self, recorder: Callback, progress: bool = False, force: bool = False) -> None:
        """Hand the events that arrived to ``recorder`` (``ProgressEvent`` only if ``progress``).

        Reads the pipe at most every ``PUMP_EVERY_SECONDS`` unless ``force``.
        """
        now = time.monotonic()
        if not force and now - self._last_pump < PUMP_EVERY_SECONDS:
            return
        self._last_pump = now
        for kind, payload in self.child.replies():
            self._receive(kind, payload, recorder, progress)

    def wait(
        self, recorder: Callback, should_stop: Callable[[], bool] | None = None
    ) -> tuple[list[int], np.ndarray]:
        """The baseline's ``(steps, curves)``, pumping its events (progress too) until then.

        Raises:
            StoppedError: ``should_stop`` said so, or the process stopped before the end.
            RuntimeError: the training failed in the process (its traceback is the message).
        """
        while self._result is None:
            if should_stop is not None and should_stop():
                self.close()
                raise StoppedError("the baseline was stopped")
            self._raise_if_ended()
            if self.child.fd is not None:
                select.select([self.child.fd], [], [], PUMP_EVERY_SECONDS)
            self.pump(recorder, progress=True, force=True)
        return self._result

    def close(self) -> None:
        """Stop the process (if it still runs) and wait for it to end (twice is harmless)."""
        self.child.close()

    def _receive(self, kind: str, payload: Any, recorder: Callback, progress: bool) -> None:
        if kind == "event":
            event: TrainingEvent = payload
            if progress or not isinstance(event, ProgressEvent):
                recorder(event)
        elif kind == "done":
            self._result = payload
        elif kind == "stopped":
            self._stopped = True
        else:
            self._failure = str(payload)

    def _raise_if_ended(self) -> None:
        """Raise if the process can no longer send the result."""
        if self._failure is not None:
            raise RuntimeError(f"the baseline's training failed:\n{self._failure}")
        if self._stopped:
            raise StoppedError("the baseline's process was stopped")
        if self.child.ended or self.child.fd is None:
            code = self.child.close()
            raise RuntimeError(f"the baseline's process ended (exit code {code}) without a result")
