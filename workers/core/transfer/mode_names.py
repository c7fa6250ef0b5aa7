"""The transfer modes' names (:mod:`workers.core.transfer.modes` implements them).

Kept apart from the modes so that a budget can validate its ``transfer_mode`` without
importing SAC.
"""

from __future__ import annotations

from typing import Literal, get_args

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
