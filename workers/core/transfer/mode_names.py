"""The transfer modes' names (:mod:`workers.core.transfer.modes` implements them).

Kept apart from the modes so that a budget can validate its ``transfer_mode`` without
importing SAC.
"""

from __future__ import annotations

from typing import Any, Literal, get_args

TransferMode = Literal["seed", "warm-start", "roll-in"]
TRANSFER_MODES: tuple[str, ...] = get_args(TransferMode)
DEFAULT_MODE: TransferMode = "warm-start"
"""The mode a budget uses unless told otherwise: the one that measured best
(``docs/simknot-core.md``, "Transfer modes")."""


def check_transfer_mode(mode: object, where: str = "transfer_mode") -> TransferMode:
    """``mode`` if it names a transfer mode.

    Raises:
        ValueError: it does not.
    """
    if mode not in TRANSFER_MODES:
        raise ValueError(f"unknown {where} {mode!r}; use one of {', '.join(TRANSFER_MODES)}")
    return mode  # type: ignore[return-value]


def with_transfer_mode(
    budget: str | dict[str, Any] | None, mode: str | None
) -> str | dict[str, Any] | None:
    """``budget`` (a profile name or an override object) with ``transfer_mode`` set to ``mode``.

    ``mode`` ``None`` leaves the budget as it is; a budget that names another mode is refused.

    Raises:
        ValueError: ``mode`` names no mode, or the budget names another.
    """
    if isinstance(budget, dict) and "transfer_mode" in budget:
        check_transfer_mode(budget["transfer_mode"], "budget.transfer_mode")
    if mode is None:
        return budget
    check_transfer_mode(mode)
    values: dict[str, Any] = (
        {"profile": budget or "cpu"} if not isinstance(budget, dict) else dict(budget)
    )
    inside = values.get("transfer_mode")
    if inside is not None and inside != mode:
        raise ValueError(f"transfer_mode {mode!r} disagrees with budget.transfer_mode {inside!r}")
    return {**values, "transfer_mode": mode}
