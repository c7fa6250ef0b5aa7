"""Tasks: an env id, its kwargs, a reward variant, a discretisation, and the probed spaces."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import Float, String, Text
from sqlalchemy.orm import Mapped, mapped_column

from service.db.base import NEVER_REUSE_IDS, Base, JSONType, UTCDateTime, utcnow


class Task(Base):
    """One RL task. ``status`` is ``probing`` until a worker has described its spaces."""

    __tablename__ = "tasks"
    __table_args__ = NEVER_REUSE_IDS

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    env_id: Mapped[str] = mapped_column(String(300))
    env_kwargs: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)
    reward: Mapped[str] = mapped_column(String(20), default="default")
    threshold: Mapped[float | None] = mapped_column(Float, default=None)
    discretize: Mapped[str | dict[str, Any] | None] = mapped_column(JSONType, default=None)
    """``None`` (as it is), ``"seed"`` (the seed's grids) or ``{bins, low, high, actions}``."""
    status: Mapped[str] = mapped_column(String(20), default="probing")
    kind: Mapped[str | None] = mapped_column(String(20), default=None)
    spaces: Mapped[dict[str, Any] | None] = mapped_column(JSONType, default=None)
    error: Mapped[str | None] = mapped_column(Text, default=None)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
