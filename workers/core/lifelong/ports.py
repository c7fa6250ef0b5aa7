"""What a lifelong step needs from outside the core: its settings and three small ports.

One step (``workers.core.lifelong.step``) is the same computation wherever it runs; only these
differ. ``simknot lifelong`` plugs in a folder (``workers.core.lifelong.folder``); the
``sequence`` job plugs in the service over HTTP (``workers.jobs.sequence``).

* :class:`EntrySource`: where the knowledge base's entries come from (and how they are scored);
* :class:`StepSink`: where the curves and the step's results go;
* :class:`Consolidator`: how a step's policy and data become an entry;
* a ``BaselineStore`` (optional): where scratch baselines are reused from
  (``workers.core.lifelong.baseline``).

Entries are named by *public* ids (the folder's entry ids offline, the service's entry ids in
a job): every similarity row, choice and forgetting record a step returns uses them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np

from workers.core.dataset import Dataset
from workers.core.envs import EnvInfo, TaskSpec, describe_env
from workers.core.knowledge import KnowledgeEntry
from workers.core.knowledge.forgetting import ForgettingRecord
from workers.core.lifelong.baseline import BaselineStore
from workers.core.models import ModelConfig
from workers.core.policies import Policy
from workers.core.ppo import PPOTrainer
from workers.core.sac import SACTrainer
from workers.core.sac.events import TrainingEvent
from workers.core.sac.source_agent import SourceAgent
from workers.core.tabular.qlearning import CurvePoint
from workers.core.tabular.value_transfer import Score
from workers.core.transfer import TransferBudget
from workers.core.transfer.simknot import EntryScorer

StepKind = Literal["continuous", "discrete"]


@dataclass(frozen=True)
class LifelongTask:
    """One task of a sequence (``name`` is for people; selection never sees it)."""

    name: str
    spec: TaskSpec
    threshold: float | None = None
    """The return that counts as solved, for the time-to-threshold metric (SPEC §2)."""


@dataclass(frozen=True)
class LifelongSettings:
    """How every step of a sequence learns (a sequence file's top-level keys).

    The defaults are the sequence file's and the API's (``contract.jobs``); a test keeps them
    equal.
    """

    method: str = "simknot"
    """``simknot``, ``simknot-lss``, ``sac`` or ``sac-fbo`` (continuous tasks)."""
    budget: str | dict[str, Any] = "cpu"
    """A profile name or an override object; phases follow each task's env family."""
    seeds: tuple[int, ...] = (0,)
    """Stacked target seeds, the same for the transfer and its scratch baseline."""
    baseline: bool = True
    """Also learn each task from scratch on the same seeds (Eq. 6.1 needs it)."""
    guard: bool = False
    """Learn from scratch when no entry beats the null score (``workers.core.transfer.guard``)."""
    discrete_similarity: Score = "state"
    """Which Chapter 4 score chooses a discrete target's source: mean I^S or mean I^A."""
    concurrent_baseline: bool | None = None
    """Train a continuous step's baseline in a second process beside its transfer run
    (``None``: when there is a spare core and the training is long enough; see
    ``workers.core.lifelong.baseline``)."""
    reuse_baselines: bool = True
    """Reuse a stored baseline with the same task, seeds, budget and code version, and store
    the ones trained (when the ports have a ``baselines`` store)."""
    sample_ahead: bool | None = None
    """Train the next continuous step's sampling phase in a second process while this step
    learns (``None``: when there is a spare core and the phase is long enough; see
    ``workers.core.lifelong.ahead``). Nothing a step computes changes."""

    def runs_baseline(self, kind: StepKind) -> bool:
        """Whether a step of this kind trains a scratch baseline (``sac`` *is* one)."""
        return self.baseline and (kind == "discrete" or self.method != "sac")


@dataclass(frozen=True)
class TrainingRun:
    """One training of a step whose curves are recorded: its transfer run or its baseline."""

    position: int
    role: Literal["transfer", "baseline"]
    method: str
    """What learns: a SimKnoT method, ``sac``, ``value-state`` / ``value-action`` or
    ``q-learning``."""
    total: int
    """Its length: environment steps (continuous) or training episodes (discrete)."""
    budget: dict[str, Any]
    task: LifelongTask
    span: tuple[float, float] = (0.0, 1.0)
    """The share of its step's work it covers, for progress (the transfer comes first)."""


@dataclass(frozen=True)
class Knowledge:
    """What a step consolidates: seed 0's policy and data, or its Q table (Chapter 4)."""

    kind: StepKind
    position: int
    """The step that stores it (0 for a single training)."""
    task: LifelongTask
    env_info: EnvInfo
    final_return: float | None
    seed: int
    metadata: dict[str, Any]
    """Joins the entry's record: the task's name, the source it transferred from, and that
    alignment's references, margin and diagnostics."""
    dataset: Dataset | None = None
    policy: Policy | None = None
    model_config: ModelConfig | None = None
    q_table: np.ndarray | None = None
    env_steps: int = 0
    """The transitions a Q table was learned from (discrete)."""
    state_values: np.ndarray | None = None
    """The policy's value of each dataset row's state: distilled into the entry's critic."""
    source_agent: SourceAgent | None = None
    """A SAC policy's Q critics and temperature, kept for warm starts."""

    @classmethod
    def of_training(
        cls, trainer: SACTrainer | PPOTrainer, position: int, task: LifelongTask,
        final_return: float | None, metadata: dict[str, Any], model_config: ModelConfig,
    ) -> Knowledge:  # fmt: skip
        """Seed 0 of a SAC (or APGT's PPO) training: its data, policy, its states' values.

        A SAC training's critics and temperature come too (what a warm start continues from).
        """
        dataset, seed = trainer.dataset(0), trainer.seeds[0]
        agent = trainer.source_agent(0) if isinstance(trainer, SACTrainer) else None
        return cls(
            "continuous", position, task, describe_env(trainer.envs[0]), final_return, seed,
            metadata, dataset=dataset, policy=trainer.policy(0), model_config=model_config,
            state_values=trainer.policy_values(0, dataset.obs), source_agent=agent,
        )  # fmt: skip


@dataclass
class Learned:
    """A step learned and measured, its knowledge not yet stored (``close`` frees it)."""

    result: StepResult
    knowledge: Knowledge
    close: Callable[[], None]


@dataclass(frozen=True)
class StepResult:
    """What one step of a sequence produced (``entry_id`` and ``forgetting``: once stored)."""

    position: int
    task: LifelongTask
    kind: StepKind
    similarity: dict[str, float]
    """Public entry id → the score that chose (Eq. 5.12, or mean I^S / I^A), over seeds."""
    similarity_details: dict[str, dict[str, Any]]
    """Public entry id → references, margin and diagnostics (continuous steps)."""
    chosen: str | None
    """The entry most seeds transferred from (``None``: learned from scratch)."""
    steps: list[int]
    """Evaluation points: environment steps, or training episodes (discrete)."""
    curves: np.ndarray
    """Mean evaluation return per seed, ``(seeds, points)``."""
    scratch_steps: list[int] | None
    scratch_curves: np.ndarray | None
    phases: list[dict[str, Any]]
    metrics: dict[str, Any]
    """``total_reward``, ``transferred``, ``guard``, and beside a baseline SPEC §2's metrics
    and Table 5.1's periods (discrete: ``value_similarity``, ``similarity_score``)."""
    eval_episodes: int
    entry_id: str | None = None
    forgetting: list[ForgettingRecord] = field(default_factory=list)
    """Every entry's policy evaluated again after the step, by public id."""


class Recorder(Protocol):
    """Where one training's curves and progress go."""

    def __call__(self, event: TrainingEvent) -> None:
        """A SAC training event (evaluations, episodes, progress)."""

    def on_eval(self, point: CurvePoint) -> None:
        """A Q-learning evaluation."""

    def on_phase(self, phase: str) -> None:
        """A discrete transfer entered ``phase``."""

    def close(self) -> None:
        """The training is over: send what is buffered."""


class EntrySource(Protocol):
    """Where the knowledge base's entries come from."""

    def entries(self, kind: StepKind | None = None) -> Mapping[str, KnowledgeEntry]:
        """The entries as they are now (``kind``: only that kind), by public id."""

    def scorer(self, run: TrainingRun, budget: TransferBudget) -> EntryScorer | None:
        """How a continuous target scores the entries (``None``: here, one after another)."""


class Consolidator(Protocol):
    """How a step's knowledge becomes an entry."""

    def store(self, knowledge: Knowledge, should_stop: Callable[[], bool] | None) -> str:
        """Consolidate ``knowledge`` (index, models, files); the new entry's public id."""


class StepSink(Protocol):
    """Where curves and results go, and what an earlier delivery already did."""

    def recorder(self, run: TrainingRun) -> Recorder:
        """Where the curves of ``run`` go."""

    def done_before(self, position: int) -> bool:
        """Whether this step finished earlier (a redelivered job): it is skipped."""

    def started(self, position: int, task: LifelongTask) -> None:
        """The step begins."""

    def entering(self, position: int, phase: str) -> None:
        """The step enters a phase outside its trainings: ``consolidating``, ``evaluating``."""

    def measured(self, result: StepResult) -> None:
        """The step learned and was measured; its consolidation begins."""

    def finished(self, result: StepResult) -> None:
        """The step is stored and every entry re-evaluated."""


@dataclass(frozen=True)
class StepPorts:
    """The three ports of a run, its cooperative stop, and an optional baseline store."""

    entries: EntrySource
    consolidator: Consolidator
    sink: StepSink
    should_stop: Callable[[], bool] | None = None
    baselines: BaselineStore | None = None
    """Where scratch baselines are reused from and kept (``None``: none is reused)."""


def public_ids(entries: Mapping[str, KnowledgeEntry]) -> dict[str, str]:
    """The core's entry id → the public id ``entries`` are keyed by."""
    return {entry.id: public for public, entry in entries.items()}


def seed_tuple(seeds: Sequence[int]) -> tuple[int, ...]:
    """Seeds as the settings keep them."""
    return tuple(int(seed) for seed in seeds)
