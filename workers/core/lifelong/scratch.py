"""How a continuous step gets its scratch baseline: one of the four ways of ``baseline``.

:class:`ScratchBaseline` is decided before the transfer run starts (a concurrent baseline
must start with it), follows the transfer run through :meth:`ScratchBaseline.following`, and
hands the step its :class:`~workers.core.lifelong.baseline.StepBaseline` afterwards.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from workers.core.lifelong.background import BaselineInBackground, LaneJob
from workers.core.lifelong.baseline import (
    BaselineSourceName,
    StepBaseline,
    StoredBaseline,
    baseline_inputs,
    baseline_key,
    code_version,
    train_from_scratch,
    trains_concurrently,
)
from workers.core.lifelong.ports import LifelongSettings, Recorder, StepPorts, TrainingRun
from workers.core.sac.events import Callback, TrainingEvent
from workers.core.stopping import StoppedError
from workers.core.transfer import TransferBudget

SIMKNOT_METHODS = frozenset({"simknot", "simknot-lss"})
"""Methods that, with no entry to transfer from, run as SAC on the same seeds (Algorithm 1)."""

SHARES: dict[BaselineSourceName, float] = {
    "reused": 1.0, "transfer-run": 1.0, "concurrent": 0.9, "trained": 0.6,
}  # fmt: skip
"""The share of a step's progress its transfer run covers, by where the baseline comes from."""


class ScratchBaseline:
    """One continuous step's baseline: looked up, planned and, if need be, started."""

    def __init__(
        self,
        transfer_run: TrainingRun,
        budget: TransferBudget,
        settings: LifelongSettings,
        ports: StepPorts,
        has_entries: bool,
        ahead: LaneJob | None = None,
    ) -> None:
        self.run = replace(transfer_run, role="baseline", method="sac")
        self.budget, self.settings, self.ports = budget, settings, ports
        spec = transfer_run.task.spec
        self.inputs = baseline_inputs(spec, settings.seeds, budget, code_version())
        self.key = baseline_key(self.inputs)
        store = ports.baselines if settings.reuse_baselines else None
        self.stored = None if store is None else store.find(self.key)
        self.source: BaselineSourceName = self._source(has_entries)
        self.recorder: Recorder | None = None
        self.background: LaneJob | None = None
        self.ahead = ahead
        """This baseline, already training in the sequence's lane (``lifelong.ahead``)."""
        self._started = time.perf_counter()

    def _source(self, has_entries: bool) -> BaselineSourceName:
        if self.stored is not None:
            return "reused"
        if not has_entries and self.settings.method in SIMKNOT_METHODS:
            return "transfer-run"
        return "concurrent" if trains_concurrently(
            self.settings.concurrent_baseline, self.budget
        ) else "trained"  # fmt: skip

    @property
    def transfer_share(self) -> float:
        """The share of the step's progress the transfer run covers."""
        return SHARES[self.source]

    @contextlib.contextmanager
    def following(self, recorder: Recorder) -> Iterator[Callback]:
        """The transfer run's callback: ``recorder``, pumping a concurrent baseline's events.

        A concurrent baseline's process starts here; on an error it is closed at once, else
        :meth:`finish` waits for it.
        """
        if self.source != "concurrent":
            yield recorder
            return
        run = replace(self.run, span=(self.transfer_share, 1.0))
        self.recorder = self.ports.sink.recorder(run)
        self._started = time.perf_counter()
        self.background = self.ahead or BaselineInBackground(
            run.task.spec, self.budget, tuple(self.settings.seeds)
        )
        try:
            yield _Pumping(recorder, self.background, self.recorder)
        except BaseException:
            self.close()
            raise

    def finish(self, steps: list[int], curves: np.ndarray) -> StepBaseline:
        """The baseline, once the transfer run (``steps``, ``curves``) ended."""
        if self.stored is not None:
            return StepBaseline(
                self.stored.steps, self.stored.curves, "reused", self.key, 0.0, self.stored.origin
            )
        if self.source == "transfer-run":
            baseline = StepBaseline(steps, curves, "transfer-run", self.key, 0.0)
            self._keep(baseline, "transfer")
            return baseline
        shared = False
        if self.source == "concurrent":
            assert self.background is not None and self.recorder is not None
            try:
                steps, curves = self.background.wait(self.recorder, self.ports.should_stop)
                shared = self.background.sampling_shared
            finally:
                self.close()
        else:
            self._started = time.perf_counter()
            steps, curves = self._train_here()
        baseline = StepBaseline(
            steps, curves, self.source, self.key, time.perf_counter() - self._started,
            ahead=self.source == "concurrent" and self.ahead is not None, sampling_shared=shared,
        )  # fmt: skip
        self._keep(baseline, "baseline")
        return baseline

    def close(self) -> None:
        """End the baseline's process and send what its recorder buffered (idempotent)."""
        if self.background is not None:
            self.background.close()
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None

    def _train_here(self) -> tuple[list[int], np.ndarray]:
        """SAC from scratch on the same seeds, in this process, after the transfer run."""
        run = replace(self.run, span=(self.transfer_share, 1.0))
        recorder = self.ports.sink.recorder(run)
        try:
            trained = train_from_scratch(
                run.task.spec, self.budget, self.settings.seeds, recorder, self.ports.should_stop
            )
        finally:
            recorder.close()
        if trained is None:
            raise StoppedError(f"the baseline of step {run.position} was stopped")
        return trained

    def _keep(self, baseline: StepBaseline, role: str) -> None:
        """Store a baseline this step trained (``role``: the training whose curves it is)."""
        store = self.ports.baselines if self.settings.reuse_baselines else None
        if store is not None:
            origin = {"position": self.run.position, "task": self.run.task.name, "role": role}
            store.keep(StoredBaseline(
                self.key, self.inputs, baseline.steps, baseline.curves, origin
            ))  # fmt: skip


class _Pumping:
    """A callback that passes the transfer run's events on and pumps the baseline's."""

    def __init__(self, transfer: Recorder, background: LaneJob, baseline: Recorder) -> None:
        self.transfer, self.background, self.baseline = transfer, background, baseline

    def __call__(self, event: TrainingEvent) -> None:
        self.transfer(event)
        self.background.pump(self.baseline)
