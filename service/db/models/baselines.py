"""Scratch baselines kept for reuse across sequences (``contract.baselines``)."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import String
from sqlalchemy.orm import Mapped, mapped_column

from service.db.base import NEVER_REUSE_IDS, Base, JSONType, UTCDateTime, utcnow


class ScratchBaseline(Base):
    """One trained scratch baseline, under the key of what it was computed from.

    The first baseline stored under a key stays (they are equal by construction: the key
    covers every input, the code version included). ``env_id`` and ``seeds`` repeat parts of
    ``inputs`` for listing.
    """

    __tablename__ = "scratch_baselines"
    __table_args__ = NEVER_REUSE_IDS

    id: Mapped[int] = mapped_column(primary_key=True)
    key: Mapped[str] = mapped_column(String(64), unique=True)
    env_id: Mapped[str] = mapped_column(String(200), index=True)
    seeds: Mapped[list[int]] = mapped_column(JSONType, default=list)
    inputs: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)
    steps: Mapped[list[int]] = mapped_column(JSONType, default=list)
    curves: Mapped[list[list[float]]] = mapped_column(JSONType, default=list)
    origin: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
