"""Runs (one seed of one training) and their metric series (learning curves)."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import BigInteger, Float, ForeignKey, Integer, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from service.db.base import NEVER_REUSE_IDS, Base, JSONType, UTCDateTime, utcnow


class Run(Base):
    """One seed of one training inside a job (e.g. ``transfer`` or its ``baseline``).

    ``info`` is what reproduces it: seed, config, package versions and git revision.
    """

    __tablename__ = "runs"
    __table_args__ = (UniqueConstraint("job_id", "name", "seed"), NEVER_REUSE_IDS)

    id: Mapped[int] = mapped_column(primary_key=True)
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(100))
    seed: Mapped[int] = mapped_column(Integer)
    config: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)
    info: Mapped[dict[str, Any]] = mapped_column(JSONType, default=dict)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class MetricSeries(Base):
    """The points of one metric key of one run."""

    __tablename__ = "metric_series"
    __table_args__ = (UniqueConstraint("run_id", "key"), NEVER_REUSE_IDS)

    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"))
    key: Mapped[str] = mapped_column(String(100))


class MetricPoint(Base):
    """One ``(step, value)`` point; the step is its natural key, so re-posts store it once."""

    __tablename__ = "metric_points"

    series_id: Mapped[int] = mapped_column(
        ForeignKey("metric_series.id", ondelete="CASCADE"), primary_key=True
    )
    step: Mapped[int] = mapped_column(BigInteger, primary_key=True, autoincrement=False)
    value: Mapped[float] = mapped_column(Float)
