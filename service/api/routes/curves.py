"""``/api/v1/curves``: several runs' learning curves in one read, with their seed band.

The dashboard draws a step's transfer and scratch curves from two reads here (one per
group of seeds) instead of one per run. Like the single-run metric reads, it runs in a
thread of its own, at most ``METRIC_READS`` at a time.
"""

from __future__ import annotations

import functools
from typing import Annotated, Final

import anyio
from fastapi import APIRouter, Query, Response
from pydantic import Field

from contract.common import MAX_ID
from service.api.constants import API_PREFIX
from service.api.deps import PrincipalDep, StoresDep
from service.api.routes.runs import METRIC_READS, json_of
from service.schemas.curves import CurveGroup
from service.store.runs import MAX_POINTS

router = APIRouter(prefix=f"{API_PREFIX}/curves", tags=["runs"])

MAX_RUNS: Final = 64
"""Runs one curve read may group (a sequence step has two groups of at most 16 seeds)."""

DESCRIPTION = f"""\
The `key` curves of up to {MAX_RUNS} runs (`?run_id=` repeated), and their band.

* `lines`: each run's curve, downsampled to at most `max_points` points like
  `GET /runs/{{id}}/metrics?max_points=` (each bucket's lowest and highest point, so peaks
  survive); `?lines=false` leaves them out.
* `band`: the steps from the group's first to its last are cut into `max_points // 2`
  buckets of equal width; per bucket, the mean and (population) std over the runs of each
  run's mean there, the lowest and highest raw point of any run, and how many runs had points.
* `missing`: runs without points for `key`. An unknown run is a 404.
"""

RunIds = Annotated[
    list[Annotated[int, Field(ge=1, le=MAX_ID)]],
    Query(alias="run_id", min_length=1, max_length=MAX_RUNS, description="A run (repeat it)."),
]


@router.get("", response_model=CurveGroup, description=DESCRIPTION)
async def get_curves(
    run_ids: RunIds,
    stores: StoresDep,
    _: PrincipalDep,
    key: Annotated[str, Query(min_length=1, max_length=100)] = "episode_return",
    max_points: Annotated[int, Query(ge=4, le=MAX_POINTS)] = 1000,
    lines: bool = True,
) -> Response:
    """Several runs' curves, downsampled, and their mean ± std band."""
    distinct = list(dict.fromkeys(run_ids))
    read = functools.partial(stores.runs.curves, distinct, key, max_points, lines)
    return await anyio.to_thread.run_sync(json_of, read, limiter=METRIC_READS)
