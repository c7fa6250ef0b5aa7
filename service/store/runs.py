"""Runs and their metric series: batch ingestion (upserts on the step) and bounded reads."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Final

from sqlalchemy import func, select
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from contract.common import Page
from contract.worker import (
    MetricBatch,
    MetricBatchAck,
    RunCreate,
)
from service.db.base import Base
from service.db.models import Job, MetricPoint, MetricSeries, Run
from service.errors import Conflict, InvalidInput, NotFound, PayloadTooLarge
from service.schemas.curves import CurveGroup
from service.schemas.runs import MetricSeriesPage, RunOut
from service.store.context import StoreContext
from service.store.curves import CurveCache, read_curve_group
from service.store.pagination import paginate
from service.store.points import (
    decode_step_cursor,
    downsampled_points,
    extent_statement,
    raw_page,
)

MAX_POINTS: Final = 10_000
"""The most points one metrics read returns: a raw page, or a downsampled series."""


UPSERT_CHUNK = 5000  # rows per statement: 3 parameters each, under PostgreSQL's 65,535


def _metric_keys(session: Session, run_ids: list[int]) -> dict[int, list[str]]:
    keys: dict[int, list[str]] = {run_id: [] for run_id in run_ids}
    rows = session.execute(
        select(MetricSeries.run_id, MetricSeries.key)
        .where(MetricSeries.run_id.in_(run_ids))
        .order_by(MetricSeries.run_id, MetricSeries.key)
    )
    for run_id, key in rows:
        keys[run_id].append(key)
    return keys


def _run_out(session: Session, run: Run, keys: list[str] | None = None) -> RunOut:
    out = RunOut.model_validate(run)
    out.metric_keys = keys if keys is not None else _metric_keys(session, [run.id])[run.id]
    return out


def _upsert_points(session: Session, rows: list[dict[str, Any]]) -> None:
    connection = session.connection()  # Core, not the ORM's bulk path: plain executemany
    insert = postgresql.insert if connection.dialect.name == "postgresql" else sqlite.insert
    table = Base.metadata.tables[MetricPoint.__tablename__]
    statement = insert(table)
    statement = statement.on_conflict_do_update(
        index_elements=[table.c.series_id, table.c.step],
        set_={"value": statement.excluded.value},
    )
    for start in range(0, len(rows), UPSERT_CHUNK):
        connection.execute(statement, rows[start : start + UPSERT_CHUNK])


class RunStore:
    """Runs (one seed of one training) and their learning curves."""

    def __init__(self, ctx: StoreContext) -> None:
        self.ctx = ctx
        self.curve_cache = CurveCache()
        """Curve groups already read (``GET /curves``), valid until their series grow."""

    def create(self, body: RunCreate) -> tuple[RunOut, bool]:
        """Get or create the run ``(job_id, name, seed)``; ``True`` if it existed."""
        for _ in range(2):  # a concurrent create of the same natural key wins once
            try:
                with self.ctx.writing() as session:
                    run = session.scalar(
                        select(Run).where(
                            Run.job_id == body.job_id, Run.name == body.name, Run.seed == body.seed
                        )
                    )
                    if run is not None:
                        return _run_out(session, run), True
                    job = session.get(Job, body.job_id)
                    if job is None:
                        raise InvalidInput("job_id", f"job {body.job_id} does not exist")
                    if job.status != "running":
                        raise Conflict(f"job {job.id} is {job.status}; it cannot add runs")
                    run = Run(
                        job_id=body.job_id,
                        name=body.name,
                        seed=body.seed,
                        config=body.config,
                        info=body.info,
                    )
                    session.add(run)
                    session.flush()
                    return _run_out(session, run), False
            except IntegrityError:
                continue
        raise Conflict(f"run {body.name!r} seed {body.seed} of job {body.job_id} is being created")

    def get(self, run_id: int) -> RunOut:
        """One run."""
        with self.ctx.reading() as session:
            return _run_out(session, self._get(session, run_id))

    def page(
        self,
        limit: int,
        cursor: str | None,
        job_id: int | None,
        sequence_id: int | None,
    ) -> Page[RunOut]:
        """Runs in creation order, by job or by sequence."""
        statement = select(Run)
        if job_id is not None:
            statement = statement.where(Run.job_id == job_id)
        if sequence_id is not None:
            statement = statement.join(Job, Job.id == Run.job_id).where(
                Job.sequence_id == sequence_id
            )
        with self.ctx.reading() as session:
            rows, next_cursor = paginate(session, statement, Run.id, limit, cursor)
            keys = _metric_keys(session, [r.id for r in rows])
            items = [_run_out(session, r, keys[r.id]) for r in rows]
            return Page(items=items, next_cursor=next_cursor)

    def add_metrics(self, run_id: int, batch: MetricBatch) -> MetricBatchAck:
        """Store a batch; a step posted again replaces its value (so redelivery stores once)."""
        total = sum(len(series.steps) for series in batch.series)
        limit = self.ctx.settings.max_metric_points
        if total > limit:
            raise PayloadTooLarge(f"{total} points in one batch; the limit is {limit}")
        for _ in range(2):
            try:
                with self.ctx.writing() as session:
                    run = self._get(session, run_id)
                    job = session.get(Job, run.job_id)
                    if job is None or job.status != "running":
                        status = job.status if job else "gone"
                        raise Conflict(f"job of run {run_id} is {status}; metrics are closed")
                    rows: list[dict[str, Any]] = []
                    for series in batch.series:
                        series_id = self._series_id(session, run_id, series.key)
                        rows.extend(
                            {"series_id": series_id, "step": step, "value": value}
                            for step, value in zip(series.steps, series.values, strict=True)
                        )
                    _upsert_points(session, rows)
                    return MetricBatchAck(run_id=run_id, points=total)
            except IntegrityError:
                continue  # a concurrent batch created the same series first
        raise Conflict(f"metric series of run {run_id} are being created concurrently; retry")

    def metrics(
        self,
        run_id: int,
        key: str,
        max_points: int | None = None,
        limit: int | None = None,
        cursor: str | None = None,
    ) -> MetricSeriesPage:
        """One key's points in step order: a raw page, or the series downsampled.

        Args:
            run_id: The run.
            key: The metric key.
            max_points: Downsample the whole series to at most this many points
                (``service.downsample``); a series that has no more comes back whole.
            limit: Raw points per page (default and most: ``MAX_POINTS``).
            cursor: ``next_cursor`` of the previous raw page.

        Raises:
            NotFound: no such run, or the run has no points for ``key``.
            InvalidInput: ``max_points`` together with ``limit`` or ``cursor``, or a
                malformed ``cursor``.
        """
        if max_points is not None and (limit is not None or cursor is not None):
            field = "cursor" if cursor is not None else "limit"
            raise InvalidInput(field, "pages raw points; max_points downsamples: use one")
        after = decode_step_cursor(cursor) if cursor is not None else -1
        with self.ctx.reading() as session:
            series_id = self._existing_series(session, run_id, key)
            connection = session.connection()
            extent = {"series_id": series_id}
            total, first, last = connection.execute(extent_statement(), extent).one()
            downsampled, next_cursor = False, None
            if max_points is not None and total > max_points:
                downsampled = True
                points = downsampled_points(connection, series_id, first, last, max_points)
            else:  # a raw page (all of a series no longer than max_points)
                page = max_points or limit or MAX_POINTS
                points, next_cursor = raw_page(connection, series_id, after, page)
        return MetricSeriesPage(
            run_id=run_id,
            key=key,
            total_points=total,
            downsampled=downsampled,
            points=points,
            next_cursor=next_cursor,
        )

    def curves(
        self, run_ids: Sequence[int], key: str, max_points: int, lines: bool = True
    ) -> CurveGroup:
        """Several runs' ``key`` curves downsampled, and their band (``service.store.curves``).

        Raises:
            NotFound: one of ``run_ids`` is not a run.
        """
        with self.ctx.reading() as session:
            return read_curve_group(session, run_ids, key, max_points, lines, self.curve_cache)

    def count_points(self, run_id: int) -> int:
        """All points of a run (for tests and benchmarks)."""
        with self.ctx.reading() as session:
            return (
                session.scalar(
                    select(func.count())
                    .select_from(MetricPoint)
                    .join(MetricSeries, MetricSeries.id == MetricPoint.series_id)
                    .where(MetricSeries.run_id == run_id)
                )
                or 0
            )

    @staticmethod
    def _series_id(session: Session, run_id: int, key: str) -> int:
        series_id = session.scalar(
            select(MetricSeries.id).where(MetricSeries.run_id == run_id, MetricSeries.key == key)
        )
        if series_id is None:
            series = MetricSeries(run_id=run_id, key=key)
            session.add(series)
            session.flush()
            series_id = series.id
        return series_id

    @classmethod
    def _existing_series(cls, session: Session, run_id: int, key: str) -> int:
        cls._get(session, run_id)
        series_id = session.scalar(
            select(MetricSeries.id).where(MetricSeries.run_id == run_id, MetricSeries.key == key)
        )
        if series_id is None:
            raise NotFound(f"metric key of run {run_id}", repr(key))
        return series_id

    @staticmethod
    def _get(session: Session, run_id: int) -> Run:
        run = session.get(Run, run_id)
        if run is None:
            raise NotFound("run", run_id)
        return run
