"""Curve groups: several runs' learning curves, downsampled, and their mean ± std band."""

from __future__ import annotations

from pydantic import BaseModel
from typing_extensions import TypedDict  # pydantic needs it (not typing.TypedDict) before 3.12

from service.schemas.runs import CurvePoint


class BandPoint(TypedDict):
    """One bucket of a group's band: the seeds' mean, std, envelope and count there.

    ``step`` is the mean step of the bucket's points; ``mean`` and ``std`` are over the runs
    that have points in the bucket (each run counted once, by its mean in the bucket;
    population std, as the PNG figures draw it); ``min`` and ``max`` are the lowest and
    highest raw point of any run in the bucket, so a peak survives the averaging.
    """

    step: float
    mean: float
    std: float
    min: float
    max: float
    n: int


class CurveLine(BaseModel):
    """One run's curve, downsampled by min/max buckets (``service.downsample``)."""

    run_id: int
    name: str
    seed: int
    total_points: int
    downsampled: bool
    points: list[CurvePoint]


class CurveGroup(BaseModel):
    """What ``GET /api/v1/curves`` answers."""

    key: str
    max_points: int
    lines: list[CurveLine]
    """Each run's own curve (empty when ``lines=false``), in the order the runs were asked."""
    band: list[BandPoint]
    """The runs' mean ± std per bucket of equal step width, in step order."""
    missing: list[int]
    """Runs asked for that have no points for ``key`` (they are in neither list)."""
