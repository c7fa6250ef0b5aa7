"""Work a sequence starts ahead of its steps: the next sampling phase, every baseline.

**Sampling ahead.** Algorithm 1's first phase needs no knowledge base.

A step's transfer run starts with ``I_preTL`` steps of plain SAC from scratch (``sampling``)
whatever the knowledge base holds; only what follows (aligning, the choice, the transfer)
reads it. So while step t learns, a child process (``workers.core.lifelong.ahead_process``,
a fresh interpreter, one torch thread) trains step t+1's sampling phase and leaves a
checkpoint of its trainer; step t+1 continues from it (``TransferRequest.sampled``) instead
of sampling on its own critical path. A checkpoint resumes exactly (the trainer's tests pin
it), so the step's curves, data, similarities and choices are the ones it has without this.

The child runs at a lower priority than the running step's transfer run and its aligning
children, and above the baselines: it mostly fills cores they leave free.

**Baselines ahead.** A scratch baseline needs nothing from any step, so a sequence hands every
baseline its steps will train beside their transfer runs to one :class:`BaselineLane` at its
start (:func:`plan_baseline_lane`). The lane trains them one after another at the lowest
priority, on whatever core the running step leaves free (the whole first step, whose
baseline is its transfer run); a step waits for its own at its end, as it waited for one it
had started itself. Each baseline is the same computation as before (same child, same code),
so its curves are the same.
"""

from __future__ import annotations

import contextlib
import select
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from workers.core.child_process import ChildProcess
from workers.core.envs import TaskSpec, is_discrete_task, task_family
from workers.core.lifelong.background import BaselineJob, BaselineLane, LaneJob
from workers.core.lifelong.baseline import (
    BaselineStore,
    baseline_inputs,
    baseline_key,
    code_version,
    trains_concurrently,
)
from workers.core.lifelong.ports import LifelongSettings, LifelongTask
from workers.core.lifelong.scratch import SIMKNOT_METHODS
from workers.core.lifelong.shared_sampling import PublishedSampling, SharedSamplings
from workers.core.sac import SACConfig, SACTrainer
from workers.core.sac.events import TrainingEvent
from workers.core.stopping import StoppedError
from workers.core.transfer.budget import TransferBudget, budget_for
from workers.core.transfer.simknot import METHODS, Phase, SampledStart

CHILD_MODULE = "workers.core.lifelong.ahead_process"
MIN_SAMPLING_STEPS = 1_000
"""Shorter sampling phases take about as long as starting a process (importing torch)."""
POLL_SECONDS = 0.5
SAMPLING_METHODS = frozenset(METHODS)
"""The continuous methods whose runs begin with Algorithm 1's sampling phase (not APGT)."""


def samples_ahead(choice: bool | None, budget: TransferBudget, spare_cores: int) -> bool:
    """Whether a step's sampling phase is trained ahead (``choice`` ``None``: auto).

    Auto: when the machine has a spare core and the phase is long enough to repay a process.
    """
    if choice is not None:
        return choice
    return spare_cores >= 1 and budget.sampling_steps >= MIN_SAMPLING_STEPS


def train_sampling_phase(
    spec: TaskSpec,
    budget: TransferBudget,
    seeds: Sequence[int],
    config: SACConfig,
    should_stop: Callable[[], bool] | None = None,
) -> SampledStart | None:
    """The ``sampling`` phase of ``run_transfer`` on its own (``None``: it was stopped)."""
    trainer = SACTrainer(spec, seeds, config)
    events: list[TrainingEvent] = []
    segment = trainer.train(
        budget.sampling_steps, callback=events.append, should_stop=should_stop, phase="sampling"
    )
    if segment.stopped:
        trainer.close()
        return None
    phase = Phase("sampling", 0, trainer.num_steps, segment.updates, segment.seconds)
    return SampledStart(trainer, phase, events)


class SamplingAhead:
    """One task's sampling phase, training in a child process until :meth:`take` it.

    With ``share``, the child also publishes the phase there for the step's baseline in the
    lane (``workers.core.lifelong.shared_sampling``).

    Use it as a context manager (or call :meth:`close`): the process and its checkpoint
    folder never outlive it.
    """

    def __init__(
        self,
        spec: TaskSpec,
        budget: TransferBudget,
        seeds: Sequence[int],
        config: SACConfig,
        share: SharedSamplings | None = None,
    ) -> None:
        self.folder = Path(tempfile.mkdtemp(prefix="simknot-ahead-"))
        self.child = ChildProcess(CHILD_MODULE)
        shared = None if share is None else str(share.directory)
        self.child.send("sample", (spec, budget, tuple(seeds), config, str(self.folder), shared))

    def __enter__(self) -> SamplingAhead:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def take(self, should_stop: Callable[[], bool] | None = None) -> SampledStart:
        """Wait for the phase, then the trainer where it left off (the process ends).

        Raises:
            StoppedError: ``should_stop`` said so, or the child was stopped.
            RuntimeError: the child failed (its traceback is the message) or ended early.
        """
        try:
            phase, events = self._wait(should_stop)
            trainer = SACTrainer.load_checkpoint(self.folder)
        finally:
            self.close()
        return SampledStart(trainer, phase, events)

    def _wait(self, should_stop: Callable[[], bool] | None) -> tuple[Phase, list[TrainingEvent]]:
        while True:
            if should_stop is not None and should_stop():
                raise StoppedError("stopped while waiting for the sampling ahead")
            for kind, payload in self.child.replies():
                if kind == "done":
                    phase, events = payload
                    return phase, events
                if kind == "stopped":
                    raise StoppedError("the sampling ahead was stopped")
                raise RuntimeError(f"sampling ahead failed in its process:\n{payload}")
            if self.child.ended or self.child.fd is None:
                code = self.child.close()
                raise RuntimeError(f"the sampling ahead ended (exit code {code}) with no result")
            select.select([self.child.fd], [], [], POLL_SECONDS)

    def close(self) -> None:
        """Stop the process if it still runs and remove its checkpoint (twice is harmless)."""
        self.child.close()
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(self.folder)


@dataclass
class StepAhead:
    """What a sequence started for one step before the step began (all optional)."""

    sampled: SamplingAhead | PublishedSampling | None = None
    """The step's sampling phase, training in a process of its own (or published by its
    baseline's lane: ``workers.core.lifelong.shared_sampling``)."""
    baseline: LaneJob | None = None
    """The step's scratch baseline, in the sequence's baseline lane."""
    lane: BaselineLane | None = None
    """The lane itself: the step drains its replies from its callbacks, so the lane never
    waits on a full pipe for a step that has no baseline of its own in it."""

    def close(self) -> None:
        """End what only this step needed (the lane goes on with the other steps)."""
        if self.sampled is not None:
            self.sampled.close()
        if self.baseline is not None:
            self.baseline.close()


def plan_baseline_lane(
    tasks: Sequence[LifelongTask],
    settings: LifelongSettings,
    has_entries: Callable[[], bool],
    store: BaselineStore | None,
    done: Callable[[int], bool],
) -> tuple[list[BaselineJob], dict[int, int]]:
    """The baselines a sequence can train ahead, in step order: ``(jobs, position → job)``.

    A step's baseline goes in the lane when the step would train it beside its transfer run
    (``concurrent``: a spare core, ``trains_concurrently``): not when it is reused (stored
    already, or trained or kept by an earlier step with the same key), nor when the step's
    transfer run is its baseline (no continuous entry before it), nor for steps done before
    (``done``). A task that cannot be built gets none (its step fails with its own error).
    The step decides again when it runs; a lane job it does not need is left unused.

    Args:
        tasks: The sequence.
        settings: Its settings.
        has_entries: Whether the knowledge base holds a continuous entry already (asked
            once, and only if some step may need the lane).
        store: Where baselines are reused from (``None``: nowhere).
        done: Whether a step finished before (a redelivered job); asked only for the steps
            that would otherwise get a lane job.
    """
    jobs: list[BaselineJob] = []
    positions: dict[int, int] = {}
    if settings.method not in SAMPLING_METHODS or not settings.runs_baseline("continuous"):
        return jobs, positions
    planned: set[str] = set()
    reusing = store is not None and settings.reuse_baselines
    known: list[bool] = []  # has_entries(), once asked
    continuous_before = False  # an earlier step of the sequence stores a continuous entry
    for position, task in enumerate(tasks):
        budget = continuous_budget(task.spec, settings)
        if budget is None:
            continue
        entries_before = continuous_before
        continuous_before = True
        if not trains_concurrently(settings.concurrent_baseline, budget):
            continue
        if not entries_before:
            known = known or [has_entries()]
            entries_before = known[0]
        own_baseline = not entries_before and settings.method in SIMKNOT_METHODS
        key = baseline_key(baseline_inputs(task.spec, settings.seeds, budget, code_version()))
        seen = reusing and (key in planned or (store is not None and store.find(key) is not None))
        planned.add(key)
        if own_baseline or seen or done(position):
            continue
        positions[position] = len(jobs)
        jobs.append((task.spec, budget, tuple(settings.seeds)))
    return jobs, positions


def continuous_budget(spec: TaskSpec, settings: LifelongSettings) -> TransferBudget | None:
    """The transfer budget of a continuous task.

    ``None`` for a discrete task, or one that cannot be built (its step reports that, in its
    own phase).
    """
    try:
        if is_discrete_task(spec):
            return None
        return budget_for(settings.budget, task_family(spec))
    except Exception:
        return None
