"""Run and metric bodies."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, Field

from service.schemas.common import Output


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


class MetricPointOut(BaseModel):
    """One point of a learning curve."""

    step: int
    value: float


class MetricSeriesOut(BaseModel):
    """The points of one key (downsampled when ``total_points`` exceeds ``max_points``)."""

    run_id: int
    key: str
    total_points: int
    downsampled: bool
    points: list[MetricPointOut]
