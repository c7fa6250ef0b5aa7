"""What a transfer run records of its transfer slot, with the ids its reader knows.

A run's summary names entries by their knowledge-base ids; a lifelong step or a service job
shows them by its own (public) ids. :func:`transfer_slot_record` gives the mode, the judge's
verdicts (every candidate's Eq. 5.12 score beside the return it reached on the target), the
plan each seed transferred and how a warm start began, with the ids mapped.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from workers.core.transfer.simknot import TransferResult


def transfer_slot_record(result: TransferResult, to_public: Mapping[str, Any]) -> dict[str, Any]:
    """``transfer_mode``, ``judge``, ``plans``, ``warm_start`` and ``skill_ratios`` (JSON)."""

    def public(entry_id: Any) -> Any:
        return to_public.get(entry_id, entry_id)

    verdicts = None
    if result.verdicts is not None:
        verdicts = []
        for verdict in result.verdicts:
            values = verdict.to_dict()
            values["candidates"] = [
                {**c, "entry_id": public(c["entry_id"])} for c in values["candidates"]
            ]
            verdicts.append(values)
    plans = [
        None if plan is None else {**plan.describe(), "entry_id": public(plan.entry.id)}
        for plan in result.plans
    ]
    return {
        "transfer_mode": result.budget.transfer_mode,
        "judge": verdicts,
        "plans": plans,
        "warm_start": list(result.warm_start),
        "skill_ratios": [None if r is None else r.to_dict() for r in result.skill_ratios],
    }
