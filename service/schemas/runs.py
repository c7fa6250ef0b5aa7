"""Run and metric bodies."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field
from typing_extensions import TypedDict  # pydantic needs it (not typing.TypedDict) before 3.12

from contract.common import Output


class RunOut(Output):
    """One seed of one training inside a job, and the metric keys it has recorded."""

    id: int
    job_id: int
    name: str
    seed: int
    config: dict[str, Any]
    info: dict[str, Any]
    metric_keys: list[str] = Field(default_factory=list)
    created_at: datetime


class CurvePoint(TypedDict):
    """One point of a learning curve (a plain dict: a page holds up to ``MAX_POINTS``)."""

    step: int
    value: float


class MetricSeriesPage(BaseModel):
    """A series' points: a raw page (``next_cursor`` continues it) or a downsampled series.

    Its points are ``TypedDict`` s, which validate about four times faster than models: a page
    of ``MAX_POINTS`` (``service.store.runs``) is built while other requests wait for the GIL.
    """

    run_id: int
    key: str
    total_points: int
    """Points of the whole series."""
    downsampled: bool
    """Whether ``points`` is the series downsampled (``max_points`` below ``total_points``)."""
    points: list[CurvePoint]
    next_cursor: str | None = None
    """Pass as ``cursor`` for the raw points after these; ``None`` on the last page."""
