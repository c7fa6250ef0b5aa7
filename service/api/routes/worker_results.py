"""``/api/v1/worker/...``: results workers post (runs, metrics, artifacts, entries, steps)."""

from __future__ import annotations

import tempfile
from typing import Annotated

from fastapi import APIRouter, Path, Request, Response, status
from starlette.concurrency import run_in_threadpool

from contract.worker import (
    ArtifactCreate,
    EntryCreate,
    MetricBatch,
    MetricBatchAck,
    RunCreate,
    StepUpdate,
)
from service.api.constants import API_PREFIX
from service.api.deps import IdPath, RequiredKey, StoresDep, WorkerDep
from service.api.offloop import json_body_openapi, validated
from service.api.responses import created, json_body
from service.schemas.artifacts import ArtifactOut
from service.schemas.knowledge import EntryOut
from service.schemas.runs import RunOut
from service.schemas.sequences import StepOut

router = APIRouter(prefix=f"{API_PREFIX}/worker", tags=["worker"])

SPOOL_BYTES = 8 * 1024 * 1024


@router.post("/runs", status_code=status.HTTP_201_CREATED, response_model=RunOut)
def create_run(body: RunCreate, stores: StoresDep, _: WorkerDep) -> Response:
    """Get or create the run ``(job_id, name, seed)`` (200 if it existed)."""
    run, existed = stores.runs.create(body)
    code = status.HTTP_200_OK if existed else status.HTTP_201_CREATED
    return json_body(run, code, {"Location": f"/api/v1/runs/{run.id}"})


@router.post(
    "/runs/{run_id}/metrics",
    response_model=MetricBatchAck,
    openapi_extra=json_body_openapi(MetricBatch),
)
async def post_metrics(
    run_id: IdPath, request: Request, stores: StoresDep, _: WorkerDep
) -> Response:
    """A batch of points (up to ``SIMKNOT_MAX_METRIC_POINTS``, 100,000 by default).

    NaN and infinities are 422s; a step posted again replaces its value, so a redelivered job
    stores each point once. The body is parsed and validated in a thread (a large batch would
    hold the event loop).
    """
    raw = await request.body()

    def store() -> MetricBatchAck:
        return stores.runs.add_metrics(run_id, validated(MetricBatch, raw))

    return json_body(await run_in_threadpool(store))


@router.post("/artifacts", status_code=status.HTTP_201_CREATED, response_model=ArtifactOut)
def register_artifact(
    body: ArtifactCreate, stores: StoresDep, _: WorkerDep, key: RequiredKey
) -> Response:
    """Register an artifact (needs ``Idempotency-Key``).

    Upload its bytes next, unless ``uri`` already points into the store.
    """
    artifact, replayed = stores.artifacts.register(body, key)
    return created(artifact, f"/api/v1/artifacts/{artifact.id}", replayed)


@router.put(
    "/artifacts/{artifact_id}/content",
    response_model=ArtifactOut,
    openapi_extra={"requestBody": {"content": {"application/octet-stream": {}}, "required": True}},
)
async def upload_artifact(
    artifact_id: IdPath, request: Request, stores: StoresDep, _: WorkerDep
) -> Response:
    """The artifact's bytes as the raw body (up to ``SIMKNOT_MAX_ARTIFACT_BYTES``)."""
    with tempfile.SpooledTemporaryFile(max_size=SPOOL_BYTES) as spool:
        async for chunk in request.stream():
            spool.write(chunk)
        spool.seek(0)
        return json_body(await run_in_threadpool(stores.artifacts.upload, artifact_id, spool))


@router.post(
    "/knowledge-bases/{knowledge_base_id}/entries",
    status_code=status.HTTP_201_CREATED,
    response_model=EntryOut,
)
def add_entry(
    knowledge_base_id: IdPath,
    body: EntryCreate,
    stores: StoresDep,
    _: WorkerDep,
    key: RequiredKey,
) -> Response:
    """Consolidate a learned task (needs ``Idempotency-Key``, so a replay adds nothing)."""
    entry, replayed = stores.knowledge.add_entry(knowledge_base_id, body, key)
    location = f"/api/v1/knowledge-bases/{knowledge_base_id}/entries/{entry.id}"
    return created(entry, location, replayed)


@router.patch("/sequences/{sequence_id}/steps/{position}", response_model=StepOut)
def update_step(
    sequence_id: IdPath,
    position: Annotated[int, Path(ge=0)],
    body: StepUpdate,
    stores: StoresDep,
    _: WorkerDep,
) -> Response:
    """What a worker knows about a step; ``similarity`` is stored as its matrix row."""
    return json_body(stores.sequences.update_step(sequence_id, position, body))
