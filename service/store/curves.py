"""Reading several runs' curves at once: per-run min/max lines and a mean ± std band.

The band is computed by the database in one grouped scan: the steps from the group's first to
its last are cut into buckets of equal width, each run contributes its mean value in a bucket,
and the bucket's band point is the mean and std of those per-run means (plus the raw min and
max). A run's sampling grid does not have to match the others': runs that log at different
steps still average bucket by bucket.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Sequence
from functools import cache
from typing import Any

from sqlalchemy import BigInteger, Connection, Executable, and_, bindparam, func, literal, select
from sqlalchemy.orm import Session

from service.db.base import Base
from service.db.models import MetricPoint, MetricSeries, Run
from service.errors import NotFound
from service.schemas.curves import BandPoint, CurveGroup, CurveLine
from service.store.points import downsampled_points, raw_page

_POINTS = Base.metadata.tables[MetricPoint.__tablename__]


@cache
def _ends_statement() -> Executable:
    """A series' first and last step: two lookups at the ends of its primary-key range."""
    points = _POINTS.c
    series = bindparam("series_id", type_=BigInteger)

    def end(which: Any) -> Any:
        return select(which(points.step)).where(points.series_id == series).scalar_subquery()

    return select(end(func.min), end(func.max))


@cache
def _band_statement() -> Executable:
    """Per bucket of one series: count, mean step, mean, min and max value.

    A recursive CTE numbers the buckets and each joins its range of the primary key
    ``(series_id, step)``: the database reads the points in index order, with no sort of the
    whole series (a ``GROUP BY`` on a computed bucket sorts every point first).
    """
    points = _POINTS.c
    series, first, width, count = (
        bindparam(n, type_=BigInteger) for n in ("series_id", "first", "width", "buckets")
    )
    zero = literal(0, BigInteger)
    numbers = select(zero.label("i")).where(zero < count).cte("band_buckets", recursive=True)
    previous = numbers.alias()
    numbers = numbers.union_all(
        select((previous.c.i + 1).label("i")).where(previous.c.i + 1 < count)
    )
    start = first + numbers.c.i * width
    return (
        select(
            numbers.c.i,
            func.count(),
            func.avg(points.step),
            func.avg(points.value),
            func.min(points.value),
            func.max(points.value),
        )
        .select_from(numbers)
        .join(
            _POINTS,
            and_(points.series_id == series, points.step >= start, points.step < start + width),
        )
        .group_by(numbers.c.i)
    )


def _band(
    connection: Connection, ends: dict[int, tuple[int, int]], buckets: int
) -> tuple[list[BandPoint], dict[int, int]]:
    """The band over ``buckets`` buckets of the group's steps, and each series' points.

    The scan counts the points on the way, so no separate ``count(*)`` reads them again.
    """
    first = min(e[0] for e in ends.values())
    last = max(e[1] for e in ends.values())
    width = max(-(-(last - first + 1) // buckets), 1)
    count = -(-(last - first + 1) // width)
    by_bucket: dict[int, list[tuple[int, float, float, float, float]]] = {}
    totals: dict[int, int] = {}
    for series_id in ends:
        parameters = {"series_id": series_id, "first": first, "width": width, "buckets": count}
        for bucket, n, step, mean, low, high in connection.execute(_band_statement(), parameters):
            by_bucket.setdefault(int(bucket), []).append((n, step, mean, low, high))
            totals[series_id] = totals.get(series_id, 0) + n
    band: list[BandPoint] = []
    for bucket in sorted(by_bucket):
        cells = by_bucket[bucket]
        means = [float(c[2]) for c in cells]
        centre = sum(means) / len(means)
        spread = math.sqrt(sum((m - centre) ** 2 for m in means) / len(means))
        points = sum(c[0] for c in cells)
        band.append(
            BandPoint(
                step=sum(float(c[1]) * c[0] for c in cells) / points,
                mean=centre,
                std=spread,
                min=min(float(c[3]) for c in cells),
                max=max(float(c[4]) for c in cells),
                n=len(cells),
            )
        )
    return band, totals


def _line(
    connection: Connection,
    run: Run,
    series_id: int,
    extent: tuple[int, int, int],
    max_points: int,
) -> CurveLine:
    total, first, last = extent
    if total > max_points:
        points = downsampled_points(connection, series_id, first, last, max_points)
    else:
        points, _ = raw_page(connection, series_id, -1, max_points)
    return CurveLine(
        run_id=run.id,
        name=run.name,
        seed=run.seed,
        total_points=total,
        downsampled=total > max_points,
        points=points,
    )


CacheKey = tuple[tuple[int, ...], str, int, bool]
Fingerprint = tuple[tuple[int, int, int], ...]


class CurveCache:
    """The last curve groups read, each valid while its series keep their extents.

    A finished run's curve never changes (its job no longer takes metrics), so a dashboard
    that polls a finished step, or shows it to several people, reads its points once. The
    fingerprint of a group is each series' ``(id, first, last)``, two index lookups each: a
    running job appends steps beyond the last (a redelivered batch rewrites the same values),
    so points added to any series make the entry stale.
    """

    def __init__(self, max_entries: int = 256) -> None:
        self.max_entries = max_entries
        self._entries: OrderedDict[CacheKey, tuple[Fingerprint, CurveGroup]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: CacheKey, fingerprint: Fingerprint) -> CurveGroup | None:
        """The group stored under ``key`` if its fingerprint is still ``fingerprint``."""
        with self._lock:
            found = self._entries.get(key)
            if found is None or found[0] != fingerprint:
                return None
            self._entries.move_to_end(key)
            return found[1]

    def put(self, key: CacheKey, fingerprint: Fingerprint, group: CurveGroup) -> None:
        """Keep ``group`` (the least recently used entry goes when the cache is full)."""
        with self._lock:
            self._entries[key] = (fingerprint, group)
            self._entries.move_to_end(key)
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)


def read_curve_group(
    session: Session,
    run_ids: Sequence[int],
    key: str,
    max_points: int,
    lines: bool,
    cache: CurveCache | None = None,
) -> CurveGroup:
    """The runs' ``key`` curves, each downsampled to ``max_points``, and their band.

    ``cache`` answers a group whose series have not changed since it was last read.

    Raises:
        NotFound: one of ``run_ids`` is not a run.
    """
    runs = {r.id: r for r in session.scalars(select(Run).where(Run.id.in_(run_ids)))}
    for run_id in run_ids:
        if run_id not in runs:
            raise NotFound("run", run_id)
    series = dict(
        session.execute(
            select(MetricSeries.run_id, MetricSeries.id).where(
                MetricSeries.run_id.in_(run_ids), MetricSeries.key == key
            )
        ).all()
    )
    connection = session.connection()
    ends: dict[int, tuple[int, int]] = {}
    for run_id in run_ids:
        if run_id in series:
            first, last = connection.execute(_ends_statement(), {"series_id": series[run_id]}).one()
            if first is not None:
                ends[series[run_id]] = (first, last)
    present = [r for r in run_ids if r in series and series[r] in ends]
    fingerprint = tuple((s, *ends[s]) for s in sorted(ends))
    cache_key = (tuple(run_ids), key, max_points, lines)
    if cache is not None and (cached := cache.get(cache_key, fingerprint)) is not None:
        return cached
    band, totals = _band(connection, ends, max(max_points // 2, 1)) if ends else ([], {})
    group = CurveGroup(
        key=key,
        max_points=max_points,
        lines=[
            _line(connection, runs[r], series[r], (totals[series[r]], *ends[series[r]]), max_points)
            for r in present
        ]
        if lines
        else [],
        band=band,
        missing=[r for r in run_ids if r not in present],
    )
    if cache is not None:
        cache.put(cache_key, fingerprint, group)
    return group
