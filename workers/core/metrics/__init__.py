"""Transfer metrics of learning curves (SPEC.md §2; seed 2.4, 5.4 and 6.2)."""

from workers.core.metrics.curves import (
    asymptotic_return,
    jumpstart,
    time_to_threshold,
    total_reward,
)
from workers.core.metrics.periods import Period, dominance_periods, smooth
from workers.core.metrics.ratios import (
    RatioReport,
    compare_to_scratch,
    sequence_score,
    total_reward_ratio,
)

__all__ = [
    "Period",
    "RatioReport",
    "asymptotic_return",
    "compare_to_scratch",
    "dominance_periods",
    "jumpstart",
    "sequence_score",
    "smooth",
    "time_to_threshold",
    "total_reward",
    "total_reward_ratio",
]
