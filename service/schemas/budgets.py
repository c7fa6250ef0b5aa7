"""Budgets: a named profile, or a profile with some of its numbers overridden."""

from __future__ import annotations

import re
from typing import Annotated, Any, Final, Literal

from pydantic import BeforeValidator, Field

from contract.budgets import check_transfer_mode
from contract.common import MAX_STEPS

Profile = Literal["smoke", "cpu", "paper"]

BUDGET_FIELDS: Final[frozenset[str]] = frozenset(
    {
        "sampling_steps",
        "transfer_steps",
        "fbo_updates",
        "total_steps",
        "eval_every",
        "eval_episodes",
        "reba_epochs",
        "reba_min_updates",
        "model_epochs",
        "model_patience",
        "model_min_updates",
        "similarity_actions",
        "shortlist",
        "judge_candidates",
        "judge_steps",
        "bc_updates",
        "critic_warmup",
        "dynamics_updates",
        "skill_episodes",
    }
)
"""The numbers a budget object may override (the fields of the workers' ``TransferBudget``;
``tests/service/test_contract_with_workers.py`` keeps the two in step)."""
NULLABLE_FIELDS: Final[frozenset[str]] = frozenset({"model_patience"})
DISCRETE_BUDGET_FIELDS: Final[frozenset[str]] = frozenset(
    {"episodes", "sampling_episodes", "eval_every", "eval_episodes", "gamma"}
)
"""What ``budget.discrete`` may override for discrete tasks (the workers' ``TabularBudget``)."""
PROFILES: Final[tuple[str, ...]] = ("smoke", "cpu", "paper")
REBA_VARIANTS: Final[tuple[str, ...]] = ("informative", "seed-literal")
"""``budget.reba_variant``: the workers' ``ReBAConfig.variant`` names."""
DEVICE_NAMES: Final[tuple[str, ...]] = ("cpu", "cuda", "cuda:N", "auto")
"""``budget.device``: where ReBA, the models and Eq. 5.12 run (the workers'
``workers.core.nn.device.DEVICE_NAMES``; whether a worker has a GPU is its own to say)."""
TransferModeName = Literal["seed", "warm-start", "roll-in"]
MAX_BC_WEIGHT: Final[float] = 1000.0
_DEVICE = re.compile(r"cpu|auto|cuda(:\d{1,2})?")


def _bounded_count(number: Any) -> bool:
    """A JSON integer (not a boolean) in ``[0, MAX_STEPS]``."""
    return isinstance(number, int) and not isinstance(number, bool) and 0 <= number <= MAX_STEPS


def _check_budget(value: Any) -> Any:
    if isinstance(value, str):
        if value not in PROFILES:
            raise ValueError(f"unknown budget {value!r}; use one of {', '.join(PROFILES)}")
        return value
    if not isinstance(value, dict):
        raise ValueError("a budget is a profile name or an object {profile, <field>: number}")
    profile = value.get("profile", "cpu")
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; use one of {', '.join(PROFILES)}")
    for key, number in value.items():
        if key == "profile":
            continue
        if key == "discrete":
            _check_discrete(number)
            continue
        if key == "reba_variant":
            if number not in REBA_VARIANTS:
                raise ValueError(
                    f"unknown budget.reba_variant {number!r}; use one of {', '.join(REBA_VARIANTS)}"
                )
            continue
        if key in ("identity_candidate", "dynamics_map", "hand_written_maps"):
            if not isinstance(number, bool):
                raise ValueError(f"budget.{key} must be true or false")
            continue
        if key == "transfer_mode":
            check_transfer_mode(number, "budget.transfer_mode")
            continue
        if key == "bc_weight":
            if isinstance(number, bool) or not isinstance(number, int | float):
                raise ValueError(f"budget.bc_weight must be a number in [0, {MAX_BC_WEIGHT:g}]")
            if not 0.0 <= float(number) <= MAX_BC_WEIGHT:
                raise ValueError(f"budget.bc_weight must be a number in [0, {MAX_BC_WEIGHT:g}]")
            continue
        if key == "device":
            if not isinstance(number, str) or _DEVICE.fullmatch(number) is None:
                raise ValueError(
                    f"unknown budget.device {number!r}; use one of {', '.join(DEVICE_NAMES)}"
                )
            continue
        if key not in BUDGET_FIELDS:
            raise ValueError(
                f"unknown budget field {key!r}; known: {', '.join(sorted(BUDGET_FIELDS))}"
            )
        if number is None and key in NULLABLE_FIELDS:
            continue
        if not _bounded_count(number):
            raise ValueError(f"budget field {key!r} must be an integer in [0, {MAX_STEPS:,}]")
        if key == "judge_steps" and number < 1:
            raise ValueError("budget field 'judge_steps' must be at least 1")
    return {"profile": profile, **{k: v for k, v in value.items() if k != "profile"}}


def _check_discrete(value: Any) -> None:
    """``budget.discrete``: episodes of discrete tasks (Chapter 4's Q-learning)."""
    if not isinstance(value, dict):
        raise ValueError("budget.discrete is an object {episodes, sampling_episodes, ...}")
    for key, number in value.items():
        if key not in DISCRETE_BUDGET_FIELDS:
            known = ", ".join(sorted(DISCRETE_BUDGET_FIELDS))
            raise ValueError(f"unknown budget.discrete field {key!r}; known: {known}")
        if key == "gamma":
            if isinstance(number, bool) or not isinstance(number, int | float):
                raise ValueError("budget.discrete.gamma must be a number in [0, 1]")
            if not 0.0 <= float(number) <= 1.0:
                raise ValueError("budget.discrete.gamma must be a number in [0, 1]")
        elif not _bounded_count(number):
            raise ValueError(
                f"budget.discrete field {key!r} must be an integer in [0, {MAX_STEPS:,}]"
            )
        elif key in ("episodes", "eval_every", "eval_episodes") and number < 1:
            raise ValueError(f"budget.discrete field {key!r} must be positive")
    episodes, sampling = value.get("episodes"), value.get("sampling_episodes")
    if episodes is not None and sampling is not None and sampling >= episodes:
        raise ValueError("budget.discrete.sampling_episodes must be below its episodes")


Budget = Annotated[
    Profile | dict[str, Any],
    BeforeValidator(_check_budget),
    Field(examples=["smoke", {"profile": "cpu", "total_steps": 30000}]),
]
"""``"smoke"`` | ``"cpu"`` | ``"paper"`` | ``{"profile": ..., "<field>": int, ...,
"discrete": {...}}``."""
