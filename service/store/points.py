"""Reading one metric series: its extent, a raw page after a step, or min/max buckets.

The statements are built once (``functools.cache``) and shared by the run reads
(``service.store.runs``) and the curve groups (``service.store.curves``).
"""

from __future__ import annotations

from functools import cache
from typing import Any, Final

from sqlalchemy import (
    BigInteger,
    BindParameter,
    Connection,
    Executable,
    and_,
    bindparam,
    func,
    literal,
    select,
    union,
)

from service.db.base import Base
from service.db.models import MetricPoint
from service.downsample import buckets
from service.schemas.runs import CurvePoint
from service.store.pagination import decode_cursor, encode_cursor

MAX_STEP: Final = 2**62
"""Steps are below this (the worker contract); a step cursor beyond it is not ours."""


def encode_step_cursor(step: int) -> str:
    """The cursor that continues a raw page after ``step``."""
    return encode_cursor(step, "after_step")


def decode_step_cursor(cursor: str) -> int:
    """The step a cursor continues after; a malformed cursor is a 422 on ``cursor``."""
    return decode_cursor(cursor, "after_step", MAX_STEP - 1)


_POINTS = Base.metadata.tables[MetricPoint.__tablename__]


def _param(name: str) -> BindParameter[int]:
    return bindparam(name, type_=BigInteger)


@cache
def extent_statement() -> Executable:
    """How many points a series has, and its first and last step."""
    points = _POINTS.c
    return select(func.count(), func.min(points.step), func.max(points.step)).where(
        points.series_id == _param("series_id")
    )


@cache
def _page_statement() -> Executable:
    """Up to ``limit`` points after step ``after``, in step order (the primary key's)."""
    points = _POINTS.c
    return (
        select(points.step, points.value)
        .where(points.series_id == _param("series_id"), points.step > _param("after"))
        .order_by(points.step)
        .limit(_param("limit"))
    )


@cache
def _minmax_statement() -> Executable:
    """``service.downsample.minmax`` in one statement, the database doing the scan.

    A recursive CTE numbers the buckets; for each, two top-1 range scans of the primary key
    pick the steps of its lowest and highest value (ties to the earliest step); the union with
    the first and last steps, joined back to the points, is the downsampled series.
    """
    points = _POINTS.c
    series, first, last, width = (_param(n) for n in ("series_id", "first", "last", "width"))
    count = _param("buckets")
    zero = literal(0, BigInteger)
    numbers = select(zero.label("i")).where(zero < count).cte("buckets", recursive=True)
    previous = numbers.alias()
    numbers = numbers.union_all(
        select((previous.c.i + 1).label("i")).where(previous.c.i + 1 < count)
    )
    start = first + 1 + numbers.c.i * width

    def pick(*order: Any) -> Any:
        inside = and_(
            points.series_id == series,
            points.step >= start,
            points.step < start + width,
            points.step < last,
        )
        return (
            select(points.step).where(inside).order_by(*order).limit(1).correlate(numbers)
        ).scalar_subquery()

    picked = union(
        select(pick(points.value.asc(), points.step.asc()).label("step")).select_from(numbers),
        select(pick(points.value.desc(), points.step.asc()).label("step")).select_from(numbers),
        select(first.label("step")),
        select(last.label("step")),
    ).subquery("picked")
    return (
        select(points.step, points.value)
        .join(picked, and_(points.series_id == series, points.step == picked.c.step))
        .order_by(points.step)
    )


def raw_page(
    connection: Connection, series_id: int, after: int, limit: int
) -> tuple[list[CurvePoint], str | None]:
    """Up to ``limit`` points after step ``after``, and the cursor of the next page."""
    rows = connection.execute(
        _page_statement(), {"series_id": series_id, "after": after, "limit": limit + 1}
    ).all()
    points = [CurvePoint(step=step, value=value) for step, value in rows[:limit]]
    more = len(rows) > limit
    return points, encode_step_cursor(points[-1]["step"]) if more else None


def downsampled_points(
    connection: Connection, series_id: int, first: int, last: int, max_points: int
) -> list[CurvePoint]:
    """The series' first and last points and each bucket's lowest and highest point."""
    plan = buckets(first, last, max_points)
    parameters = {
        "series_id": series_id,
        "first": first,
        "last": last,
        "width": plan.width,
        "buckets": plan.count,
    }
    rows = connection.execute(_minmax_statement(), parameters).all()
    return [CurvePoint(step=step, value=value) for step, value in rows]
