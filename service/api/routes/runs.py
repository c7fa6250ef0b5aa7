"""``/api/v1/runs`` and their learning curves."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from service.api.constants import API_PREFIX
from service.api.deps import DEFAULT_PAGE, Cursor, Limit, PrincipalDep, StoresDep
from service.api.responses import json_body
from service.schemas.common import Page
from service.schemas.runs import MetricSeriesOut, RunOut

router = APIRouter(prefix=f"{API_PREFIX}/runs", tags=["runs"])


@router.get("", response_model=Page[RunOut])
async def list_runs(
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
    job_id: int | None = None,
    sequence_id: int | None = None,
) -> Response:
    """Runs (one seed of one training each), by job or by sequence."""
    return json_body(stores.runs.page(limit, cursor, job_id, sequence_id))


@router.get("/{run_id}", response_model=RunOut)
async def get_run(run_id: int, stores: StoresDep, _: PrincipalDep) -> Response:
    """A run: its seed, config, versions and git revision, and its metric keys."""
    return json_body(stores.runs.get(run_id))


@router.get("/{run_id}/metrics", response_model=MetricSeriesOut)
async def get_metrics(
    run_id: int,
    stores: StoresDep,
    _: PrincipalDep,
    key: Annotated[str, Query(min_length=1, max_length=100)] = "episode_return",
    max_points: Annotated[
        int | None,
        Query(ge=2, le=100_000, description="Downsample (LTTB; first and last kept)."),
    ] = None,
) -> Response:
    """One metric's points in step order; ``max_points`` downsamples deterministically."""
    return json_body(stores.runs.metrics(run_id, key, max_points))
