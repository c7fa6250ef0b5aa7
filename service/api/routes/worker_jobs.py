"""``/api/v1/worker/jobs``: the job state machine, driven by workers (worker tokens only)."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from contract.worker import (
    ChildJobCreate,
    Heartbeat,
    HeartbeatAck,
    JobFail,
    JobStart,
    JobSucceed,
)
from service.api.constants import API_PREFIX
from service.api.deps import IdPath, RequiredKey, StoresDep, WorkerDep
from service.api.responses import created, json_body
from service.schemas.jobs import JobOut
from service.schemas.worker import JobStarted

router = APIRouter(prefix=f"{API_PREFIX}/worker/jobs", tags=["worker"])


@router.post("/{job_id}/start", response_model=JobStarted)
def start_job(job_id: IdPath, body: JobStart, stores: StoresDep, _: WorkerDep) -> Response:
    """Claim a job when its Celery message arrives; the answer carries the job's ``spec``.

    409 means drop the message: the job ended (e.g. was cancelled) or another live worker has
    it. A job whose worker went silent can be claimed again (a redelivery resumes it).
    """
    return json_body(stores.jobs.start(job_id, body))


@router.post("/{job_id}/heartbeat", response_model=HeartbeatAck)
def heartbeat(job_id: IdPath, body: Heartbeat, stores: StoresDep, _: WorkerDep) -> Response:
    """Liveness, plus progress and phase.

    ``cancel_requested: true`` means stop now; 409 means the job was taken from this worker.
    """
    return json_body(stores.jobs.heartbeat(job_id, body))


@router.post("/{job_id}/succeed", response_model=JobOut)
def succeed_job(job_id: IdPath, body: JobSucceed, stores: StoresDep, _: WorkerDep) -> Response:
    """Finish a job with its summary numbers (the same post again is a no-op)."""
    return json_body(stores.jobs.succeed(job_id, body))


@router.post("/{job_id}/fail", response_model=JobOut)
def fail_job(job_id: IdPath, body: JobFail, stores: StoresDep, _: WorkerDep) -> Response:
    """Fail a job with the exception's message and the phase it failed in."""
    return json_body(stores.jobs.fail(job_id, body))


@router.post("", status_code=status.HTTP_201_CREATED, response_model=JobOut)
def create_child_job(
    body: ChildJobCreate, stores: StoresDep, _: WorkerDep, key: RequiredKey
) -> Response:
    """Fan out a child job of a running job (needs ``Idempotency-Key``)."""
    job, replayed = stores.jobs.create_child(body, key)
    return created(job, f"/api/v1/jobs/{job.id}", replayed)
