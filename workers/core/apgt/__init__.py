"""APGT (Zhang et al. 2024), the seed's strongest baseline: PPO biased by a source critic."""

from workers.core.apgt.config import APGTConfig
from workers.core.apgt.transfer import (
    APGTResult,
    APGTShaping,
    APGTSource,
    Archive,
    Selection,
    apgt_sources,
    run_apgt,
    select_source,
    source_advantages,
)
from workers.core.envs.mappings import DEFAULT_MAPPINGS, Mappings, StateMapping

__all__ = [
    "DEFAULT_MAPPINGS",
    "APGTConfig",
    "APGTResult",
    "APGTShaping",
    "APGTSource",
    "Archive",
    "Mappings",
    "Selection",
    "StateMapping",
    "apgt_sources",
    "run_apgt",
    "select_source",
    "source_advantages",
]
