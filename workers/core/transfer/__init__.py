"""Similarity-based transfer (Algorithms 1 and 2) and its baselines."""

from workers.core.transfer.budget import PROFILES, TransferBudget, budget_for
from workers.core.transfer.mapping import PerSeedBehaviour, TransferredPolicy
from workers.core.transfer.pairwise import (
    PairAlignment,
    PairInputs,
    PairResult,
    align,
    align_and_score,
)
from workers.core.transfer.simknot import (
    METHODS,
    Phase,
    TransferHooks,
    TransferRequest,
    TransferResult,
    run_transfer,
)

__all__ = [
    "METHODS",
    "PROFILES",
    "PairAlignment",
    "PairInputs",
    "PairResult",
    "PerSeedBehaviour",
    "Phase",
    "TransferBudget",
    "TransferHooks",
    "TransferRequest",
    "TransferResult",
    "TransferredPolicy",
    "align",
    "align_and_score",
    "budget_for",
    "run_transfer",
]
