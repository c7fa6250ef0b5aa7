"""A continuous step learned with APGT (``method: apgt``): PPO biased by a source critic.

The same skeleton as a SimKnoT step (``workers.core.lifelong.learner``): the transfer run's curves
go to the sink, a SAC scratch baseline (reused, beside it, or after it) gives Eq. 6.1, and the
step's knowledge (seed 0's PPO policy, its data, its critic's values) becomes an entry, so
later steps, APGT's or SimKnoT's, can transfer from it. APGT chooses its source through the
entries' critics and the state mappings (``workers.core.apgt``), not through Eq. 5.12: the
step's ``similarity`` row is empty and ``metrics.apgt`` holds its selections instead.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from workers.core.apgt import APGTResult, run_apgt
from workers.core.knowledge import KnowledgeEntry
from workers.core.lifelong.learner import StepReport, learn_continuous_step
from workers.core.lifelong.measures import (
    public_id,
)
from workers.core.lifelong.ports import (
    Learned,
    LifelongSettings,
    LifelongTask,
    StepPorts,
    TrainingRun,
)
from workers.core.sac.events import Callback
from workers.core.transfer import TransferBudget


@dataclass(frozen=True)
class APGTLearner:
    """APGT as a step's learner: PPO biased by the nearest source critic."""

    settings: LifelongSettings
    ports: StepPorts
    method: str = "apgt"

    def learn(
        self,
        run: TrainingRun,
        entries: Mapping[str, KnowledgeEntry],
        budget: TransferBudget,
        callback: Callback,
    ) -> APGTResult:
        """``run_apgt`` against the entries."""
        return run_apgt(
            run.task.spec, list(entries.values()), budget, self.settings.seeds,
            callback=callback, should_stop=self.ports.should_stop,
        )  # fmt: skip

    def report(self, outcome: APGTResult, to_public: Mapping[str, str]) -> StepReport:
        """No similarity row; the selections instead (``metrics.apgt``)."""
        trainer = outcome.trainer
        phase = {"name": "training", "start_step": 0, "end_step": trainer.num_steps,
                 "updates": trainer.num_updates}  # fmt: skip
        metrics = {
            "transferred": bool(outcome.sources),
            "guard": None,
            "screening": None,
            "apgt": _record(outcome, to_public),
        }
        return StepReport({}, {}, public_id(_most_chosen(outcome), to_public), [phase], metrics)


def learn_apgt(
    position: int,
    task: LifelongTask,
    entries: Mapping[str, KnowledgeEntry],
    settings: LifelongSettings,
    ports: StepPorts,
) -> Learned:
    """APGT against the continuous entries, and its SAC baseline."""
    learner = APGTLearner(settings, ports)
    return learn_continuous_step(position, task, entries, settings, ports, learner)


def _most_chosen(result: APGTResult) -> str | None:
    """The source chosen most often over every seed's selections (``None``: none)."""
    counts = Counter(s.chosen for s in result.selections).most_common(1)
    return counts[0][0] if counts else None


def _record(result: APGTResult, to_public: Mapping[str, str]) -> dict[str, Any]:
    """APGT's sources, skipped entries and selections, by public entry ids."""
    return {
        "sources": [to_public[e] for e in result.sources],
        "skipped": {to_public[e]: why for e, why in result.skipped.items()},
        "selections": [
            {**vars(s), "chosen": to_public[s.chosen],
             "distances": {to_public[e]: d for e, d in s.distances.items()}}
            for s in result.selections
        ],
        "config": result.config.to_dict(),
    }  # fmt: skip
