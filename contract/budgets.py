"""The transfer modes' names and how a body's ``transfer_mode`` joins its budget.

One definition for the service (which validates bodies) and the worker side's command line
(which reads sequence files and flags); the algorithm core keeps its own ``TransferMode``
literal (it imports nothing of ``contract``), and a test keeps the two equal
(``tests/service/test_contract_with_workers.py``).
"""

from __future__ import annotations

from typing import Any, Final

TRANSFER_MODES: Final[tuple[str, ...]] = ("seed", "warm-start", "roll-in")
"""``seed`` (Algorithm 2 as written), ``warm-start`` (the default) and ``roll-in``."""


def check_transfer_mode(mode: object, where: str = "transfer_mode") -> str:
    """``mode`` if it names a transfer mode.

    Raises:
        ValueError: it does not.
    """
    if mode not in TRANSFER_MODES:
        raise ValueError(f"unknown {where} {mode!r}; use one of {', '.join(TRANSFER_MODES)}")
    return str(mode)


def with_transfer_mode(budget: str | dict[str, Any] | None, mode: str | None) -> Any:
    """``budget`` (a profile name or an override object) with ``transfer_mode`` set to ``mode``.

    A body may name the mode beside its budget (``"transfer_mode": "seed"``) rather than
    inside it; both at once must agree. ``mode`` ``None`` leaves the budget as it is (a
    ``None`` budget becomes ``cpu`` when a mode is given).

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
