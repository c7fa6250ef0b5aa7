"""Table 6.1's protocol: which entry SimKnoT chooses for each target, over random orders.

A knowledge base holds one entry per task. Each permutation presents every task's target
``instances`` times, in a random order. Each target is sampled for the budget's ``I_preTL``
steps, aligned with and scored against every entry, and the most similar entry is chosen,
exactly as Algorithm 1 does before it transfers; the knowledge base stays as it is. The counts
say how often each entry was chosen per target.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from workers.core.envs import TaskSpec, make_env
from workers.core.envs.rewards import env_family
from workers.core.knowledge import KnowledgeEntry
from workers.core.seeding import Stream, derive_seed
from workers.core.transfer import TransferRequest, budget_for, run_transfer

ORDER_KEY = 6_100_001


@dataclass(frozen=True)
class Choice:
    """One target presentation and what was chosen for it."""

    permutation: int
    position: int
    target: str
    """The entry whose task this target is (bookkeeping; selection never sees it)."""
    chosen: str | None
    scores: dict[str, float]


def selection_only(budget: Any, family: str) -> Any:
    """The budget cut to sampling + selection: no judge, no transfer steps, FBO or training.

    The choice recorded is Eq. 5.12's (Algorithm 1's), which is what this experiment measures.
    """
    resolved = budget_for(budget, family)
    return budget_for(
        {
            **resolved.to_dict(),
            "transfer_steps": 0,
            "fbo_updates": 0,
            "judge_candidates": 0,
            "total_steps": resolved.sampling_steps,
        },
        family,
    )


def source_selection(
    entries: Sequence[KnowledgeEntry],
    permutations: int,
    budget: Any,
    seed: int = 0,
    instances: int = 2,
    on_choice: Callable[[Choice], None] | None = None,
) -> list[Choice]:
    """Run the protocol; every choice, in the order made."""
    targets = [entry for entry in entries for _ in range(instances)]
    choices: list[Choice] = []
    for permutation in range(permutations):
        rng = np.random.default_rng(derive_seed(seed, Stream.EVALUATION, ORDER_KEY, permutation))
        for position, index in enumerate(rng.permutation(len(targets))):
            target = targets[int(index)]
            task = TaskSpec(**target.meta["task"])
            env = make_env(task)
            cut = selection_only(budget, env_family(env))
            env.close()
            run_seed = int(
                derive_seed(seed, Stream.EVALUATION, ORDER_KEY, permutation, position) % 2**31
            )
            result = run_transfer(TransferRequest(task, entries, "simknot", cut, [run_seed]))
            result.trainer.close()
            choice = Choice(
                permutation,
                position,
                target.id,
                result.chosen[0],
                {k: float(r.similarity.score) for k, r in result.similarity[0].items()},
            )
            choices.append(choice)
            if on_choice is not None:
                on_choice(choice)
    return choices


def selection_counts(choices: Sequence[Choice]) -> dict[str, dict[str, int]]:
    """Target → chosen entry → how many times."""
    counts: dict[str, Counter[str]] = {}
    for choice in choices:
        counts.setdefault(choice.target, Counter())[str(choice.chosen)] += 1
    return {target: dict(counter) for target, counter in counts.items()}
