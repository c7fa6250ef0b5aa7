"""``/api/v1/jobs``."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response, status

from contract.common import Page
from service.api.constants import API_PREFIX
from service.api.deps import (
    DEFAULT_PAGE,
    Cursor,
    IdFilter,
    IdPath,
    Limit,
    OptionalKey,
    PrincipalDep,
    StoresDep,
    UserDep,
)
from service.api.responses import created, json_body
from service.jobs.kinds import JobKind, JobStatus
from service.schemas.jobs import JobCreate, JobEventOut, JobOut

router = APIRouter(prefix=f"{API_PREFIX}/jobs", tags=["jobs"])

WorkerFilter = Annotated[
    str | None, Query(min_length=1, max_length=200, description="Only jobs held by this worker.")
]


@router.post("", status_code=status.HTTP_202_ACCEPTED, response_model=JobOut)
def submit_job(body: JobCreate, stores: StoresDep, _: UserDep, key: OptionalKey) -> Response:
    """Queue a single job (sequences go through ``POST /sequences``).

    Kinds: ``probe``, ``train`` (optionally into a knowledge base), ``align`` (one target
    against one entry) or ``transfer`` (one target against a knowledge base).
    """
    job, replayed = stores.jobs.submit(body, key)
    return created(job, f"/api/v1/jobs/{job.id}", replayed, status.HTTP_202_ACCEPTED)


@router.get("", response_model=Page[JobOut])
async def list_jobs(
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
    sequence_id: IdFilter = None,
    parent_id: IdFilter = None,
    status: JobStatus | None = None,
    kind: JobKind | None = None,
    worker: WorkerFilter = None,
) -> Response:
    """Jobs in creation order, filtered by sequence, parent, status, kind or worker.

    ``worker`` is an exact name (the ``worker`` a job shows: its current or last holder).
    """
    page = stores.jobs.page(
        limit,
        cursor,
        sequence_id=sequence_id,
        parent_id=parent_id,
        status=status,
        kind=kind,
        worker=worker,
    )
    return json_body(page)


@router.get("/{job_id}", response_model=JobOut)
async def get_job(job_id: IdPath, stores: StoresDep, _: PrincipalDep) -> Response:
    """A job's status, progress, phase, error and timestamps."""
    return json_body(stores.jobs.get(job_id))


@router.get("/{job_id}/events", response_model=Page[JobEventOut])
async def list_job_events(
    job_id: IdPath,
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
) -> Response:
    """A job's history, oldest first: one event per transition.

    ``queued``, ``dispatched``, ``started``, ``phase`` (a heartbeat changed the phase),
    ``cancel_requested``, ``cancelled``, ``succeeded``, ``failed`` and ``requeued``, each with
    its ``detail``. 404 for an unknown job.
    """
    return json_body(stores.jobs.events(job_id, limit, cursor))


@router.post("/{job_id}/cancel", status_code=status.HTTP_202_ACCEPTED, response_model=JobOut)
def cancel_job(job_id: IdPath, stores: StoresDep, _: UserDep) -> Response:
    """Cancel a job and its children.

    They are ``cancelled`` at once; a running worker stops at its next heartbeat. 409 for a
    job that already succeeded or failed.
    """
    return json_body(stores.jobs.cancel(job_id), status.HTTP_202_ACCEPTED)
