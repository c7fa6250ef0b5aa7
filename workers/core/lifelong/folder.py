"""The offline ports: a knowledge-base folder, and callbacks for progress (``simknot lifelong``).

Entries are named by the folder's own entry ids. Curves stay in the returned step results; a
caller that wants to watch passes ``on_event`` (every training event, with the run it belongs
to) and ``on_step`` (each finished step).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from workers.core.child_process import available_cpus
from workers.core.knowledge import KnowledgeBase, KnowledgeEntry
from workers.core.lifelong.baseline import BaselineStore
from workers.core.lifelong.ports import (
    Knowledge,
    LifelongSettings,
    LifelongTask,
    StepKind,
    StepPorts,
    StepResult,
    TrainingRun,
)
from workers.core.lifelong.step import run_lifelong
from workers.core.sac.events import TrainingEvent
from workers.core.tabular.qlearning import CurvePoint
from workers.core.transfer import TransferBudget
from workers.core.transfer.parallel import ScoringInProcesses, worth_processes
from workers.core.transfer.simknot import EntryScorer

EventHandler = Callable[[TrainingRun, Any], None]
"""``(run, event)``: a SAC ``TrainingEvent``, a Q-learning ``CurvePoint`` or a phase name."""


@dataclass(frozen=True)
class FolderEntries:
    """Entries from a knowledge-base folder, scored here; new entries stored into it."""

    knowledge_base: KnowledgeBase
    processes: int = 1
    """Processes a target's (seed, entry) pairs may be aligned in (1: this one only)."""

    def entries(self, kind: StepKind | None = None) -> Mapping[str, KnowledgeEntry]:
        """The folder's entries by their own ids."""
        return {entry.id: entry for entry in self.knowledge_base.entries(kind)}

    def scorer(self, run: TrainingRun, budget: TransferBudget) -> EntryScorer | None:
        """Child processes align the pairs when that pays, else this one does.

        ``workers.core.transfer.parallel`` says when (``processes`` ≥ 2, targets of at least
        ``MIN_TARGET_ROWS`` rows).
        """
        if worth_processes(budget, self.processes):
            return ScoringInProcesses(self.processes)
        return None

    def store(self, knowledge: Knowledge, should_stop: Callable[[], bool] | None) -> str:
        """``KnowledgeBase.add`` (or ``add_q_table``): the new entry's id."""
        base = self.knowledge_base
        if knowledge.kind == "discrete":
            assert knowledge.q_table is not None
            entry = base.add_q_table(
                knowledge.q_table, knowledge.task.spec, knowledge.env_info,
                knowledge.final_return, knowledge.env_steps, seed=knowledge.seed,
                extra=knowledge.metadata,
            )  # fmt: skip
        else:
            assert knowledge.dataset is not None and knowledge.policy is not None
            entry = base.add(
                knowledge.dataset, knowledge.policy, knowledge.task.spec, knowledge.env_info,
                knowledge.final_return, knowledge.model_config, seed=knowledge.seed,
                extra=knowledge.metadata, should_stop=should_stop,
                state_values=knowledge.state_values, source_agent=knowledge.source_agent,
            )  # fmt: skip
        return entry.id


@dataclass(frozen=True)
class CallbackRecorder:
    """Hands every event of one training to ``on_event``."""

    run: TrainingRun
    on_event: EventHandler | None

    def __call__(self, event: TrainingEvent) -> None:
        """A SAC training event."""
        if self.on_event is not None:
            self.on_event(self.run, event)

    def on_eval(self, point: CurvePoint) -> None:
        """A Q-learning evaluation."""
        if self.on_event is not None:
            self.on_event(self.run, point)

    def on_phase(self, phase: str) -> None:
        """A discrete transfer's phase."""
        if self.on_event is not None:
            self.on_event(self.run, phase)

    def close(self) -> None:
        """Nothing is buffered."""


@dataclass(frozen=True)
class CallbackSink:
    """Results stay with the caller; ``on_step`` sees each finished step."""

    on_event: EventHandler | None = None
    on_step: Callable[[StepResult], None] | None = None

    def recorder(self, run: TrainingRun) -> CallbackRecorder:
        """Events of ``run`` go to ``on_event``."""
        return CallbackRecorder(run, self.on_event)

    def done_before(self, position: int) -> bool:
        """An offline run always starts at its first step."""
        return False

    def started(self, position: int, task: LifelongTask) -> None:
        """Nothing to announce."""

    def entering(self, position: int, phase: str) -> None:
        """Nothing to announce."""

    def measured(self, result: StepResult) -> None:
        """Nothing to record before consolidation."""

    def finished(self, result: StepResult) -> None:
        """``on_step(result)``."""
        if self.on_step is not None:
            self.on_step(result)


def run_lifelong_in_folder(
    tasks: Sequence[LifelongTask],
    knowledge_base: KnowledgeBase,
    settings: LifelongSettings,
    on_event: EventHandler | None = None,
    on_step: Callable[[StepResult], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    baselines: BaselineStore | None = None,
    processes: int | None = None,
) -> list[StepResult]:
    """:func:`run_lifelong` over a knowledge-base folder (it may start filled: Table 6.1).

    ``baselines`` (e.g. a :class:`~workers.core.lifelong.baseline.FolderBaselines`) lets the
    steps reuse scratch baselines trained before and keep the ones they train. ``processes``:
    how many processes may align a target's pairs at once (``None``: one per available CPU;
    the scores are the same for any number).
    """
    entries = FolderEntries(knowledge_base, processes or available_cpus())
    ports = StepPorts(entries, entries, CallbackSink(on_event, on_step), should_stop, baselines)
    return run_lifelong(tasks, settings, ports)
