"""Eq. 6.1, the total reward ratio, and the transfer ratio, against a scratch learner.

``r = (TR_transfer - TR_scratch) / TR_scratch``. A scratch area can be negative (HalfCheetah
and Swimmer start below zero) or near zero, where the plain ratio flips sign or explodes. The
rule here: divide by ``|TR_scratch|``, so ``r > 0`` always means "more reward than from
scratch" and ``r`` is the gain in units of the scratch area's size; and when
``|TR_scratch|`` is below ``near_zero`` times the curves' scale (the largest ``|return|`` of
either curve times the steps they span), ``r`` is undefined (``None``), because any number
would be dominated by noise. Both raw areas are always reported next to ``r``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from workers.core.metrics.curves import (
    asymptotic_return,
    jumpstart,
    time_to_threshold,
    total_reward,
)

NEAR_ZERO = 1e-3


def total_reward_ratio(
    transfer_area: float, scratch_area: float, scale: float, near_zero: float = NEAR_ZERO
) -> float | None:
    """Eq. 6.1 with the rule of this module's docstring (``None``: undefined)."""
    if abs(scratch_area) <= near_zero * abs(scale):
        return None
    return (transfer_area - scratch_area) / abs(scratch_area)


@dataclass(frozen=True)
class RatioReport:
    """A transfer curve against its scratch baseline (same task, same seeds)."""

    jumpstart: float
    scratch_jumpstart: float
    asymptotic_return: float
    scratch_asymptotic_return: float
    total_reward: float
    scratch_total_reward: float
    total_reward_ratio: float | None
    """Eq. 6.1 (``None`` when the scratch area is near zero)."""
    transfer_ratio: float | None
    """``1 + r``: the transfer area in units of the scratch area's size."""
    time_to_threshold: float | None
    scratch_time_to_threshold: float | None

    def to_dict(self) -> dict[str, float | None]:
        """Plain-JSON form."""
        return dict(vars(self))


def compare_to_scratch(
    steps: Sequence[float],
    transfer: Sequence[float],
    scratch_steps: Sequence[float],
    scratch: Sequence[float],
    threshold: float | None = None,
) -> RatioReport:
    """Every SPEC §2 metric of a transfer curve and its scratch baseline."""
    area, scratch_area = total_reward(steps, transfer), total_reward(scratch_steps, scratch)
    span = max(
        float(steps[-1]) - float(steps[0]), float(scratch_steps[-1]) - float(scratch_steps[0])
    )
    height = float(np.max(np.abs(np.concatenate([np.asarray(transfer), np.asarray(scratch)]))))
    ratio = total_reward_ratio(area, scratch_area, max(span, 1.0) * max(height, 1e-12))
    return RatioReport(
        jumpstart=jumpstart(transfer),
        scratch_jumpstart=jumpstart(scratch),
        asymptotic_return=asymptotic_return(transfer),
        scratch_asymptotic_return=asymptotic_return(scratch),
        total_reward=area,
        scratch_total_reward=scratch_area,
        total_reward_ratio=ratio,
        transfer_ratio=None if ratio is None else 1.0 + ratio,
        time_to_threshold=time_to_threshold(steps, transfer, threshold),
        scratch_time_to_threshold=time_to_threshold(scratch_steps, scratch, threshold),
    )


def sequence_score(ratios: Iterable[float | None]) -> tuple[float, int]:
    """A sequence's Eq. 6.1 score: the sum of the defined ratios, and how many were not."""
    values = list(ratios)
    defined = [r for r in values if r is not None]
    return float(sum(defined)), len(values) - len(defined)
