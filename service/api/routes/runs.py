"""``/api/v1/runs`` and their learning curves.

No handler here runs on the event loop: the run reads are plain ``def`` (FastAPI runs them in
the handler thread pool), and metric reads run in threads of their own, ``METRIC_READS`` at a
time, waiting for their turn without holding a thread. A page of points costs tens of
milliseconds of Python (holding the GIL); bounding how many run at once keeps the event loop's
share of the GIL, so ``/livez`` and light requests stay quick while heavy reads queue.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Annotated

import anyio
from fastapi import APIRouter, Query, Response
from pydantic import BaseModel

from contract.common import Page
from service.api.constants import API_PREFIX
from service.api.deps import (
    DEFAULT_PAGE,
    Cursor,
    IdFilter,
    IdPath,
    Limit,
    PrincipalDep,
    StoresDep,
)
from service.api.responses import json_body
from service.schemas.runs import MetricSeriesPage, RunOut
from service.store.runs import MAX_POINTS

router = APIRouter(prefix=f"{API_PREFIX}/runs", tags=["runs"])

METRIC_READS = anyio.CapacityLimiter(2)
"""Metric reads running at once in this process (the others wait, holding no thread)."""

METRICS_DESCRIPTION = f"""\
One metric's points in step order; one read returns at most {MAX_POINTS:,} points.

* Raw points, by page: `?limit=` (1–{MAX_POINTS:,}, default {MAX_POINTS:,}) points after
  `?cursor=` (the `next_cursor` of the previous page; `null` on the last page).
* The whole series, downsampled: `?max_points=` (2–{MAX_POINTS:,}) keeps the first and last
  points and, from each of `(max_points - 2) // 2` buckets of equal step width between them,
  the lowest and the highest point (ties to the earliest step), so every peak and drop
  survives and the same series always gives the same points. `downsampled` says whether it
  happened (a series of at most `max_points` points comes back whole); `max_points` cannot be
  combined with `limit` or `cursor` (422).

`total_points` is the size of the whole series either way.
"""

MaxPoints = Annotated[
    int | None,
    Query(
        ge=2,
        le=MAX_POINTS,
        description=f"Downsample the whole series to at most this many points (≤ {MAX_POINTS:,}"
        "): each bucket's minimum and maximum, the first and last points kept.",
    ),
]
PointLimit = Annotated[
    int | None,
    Query(
        ge=1,
        le=MAX_POINTS,
        description=f"Raw points per page (≤ {MAX_POINTS:,}, the default).",
    ),
]
PointCursor = Annotated[
    str | None,
    Query(max_length=500, description="`next_cursor` of the previous raw page."),
]


@router.get("", response_model=Page[RunOut])
def list_runs(
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
    job_id: IdFilter = None,
    sequence_id: IdFilter = None,
) -> Response:
    """Runs (one seed of one training each), by job or by sequence."""
    return json_body(stores.runs.page(limit, cursor, job_id, sequence_id))


@router.get("/{run_id}", response_model=RunOut)
def get_run(run_id: IdPath, stores: StoresDep, _: PrincipalDep) -> Response:
    """A run: its seed, config, versions and git revision, and its metric keys."""
    return json_body(stores.runs.get(run_id))


@router.get("/{run_id}/metrics", response_model=MetricSeriesPage, description=METRICS_DESCRIPTION)
async def get_metrics(
    run_id: IdPath,
    stores: StoresDep,
    _: PrincipalDep,
    key: Annotated[str, Query(min_length=1, max_length=100)] = "episode_return",
    max_points: MaxPoints = None,
    limit: PointLimit = None,
    cursor: PointCursor = None,
) -> Response:
    """One metric's points: a raw page, or the whole series downsampled."""
    read = functools.partial(stores.runs.metrics, run_id, key, max_points, limit, cursor)
    return await anyio.to_thread.run_sync(json_of, read, limiter=METRIC_READS)


def json_of(read: Callable[[], BaseModel]) -> Response:
    """``read()`` as a JSON response (serialised in the same thread)."""
    return json_body(read())
