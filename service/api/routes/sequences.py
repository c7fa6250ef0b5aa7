"""``/api/v1/sequences``."""

from __future__ import annotations

import json
from typing import Annotated

from fastapi import APIRouter, Query, Response, status
from fastapi.responses import StreamingResponse

from contract.common import Page
from service.api.constants import API_PREFIX
from service.api.deps import (
    DEFAULT_PAGE,
    Cursor,
    IdPath,
    Limit,
    OptionalKey,
    PrincipalDep,
    StoresDep,
    UserDep,
)
from service.api.responses import created, json_body
from service.errors import NotFound
from service.jobs.kinds import JobStatus
from service.schemas.artifacts import ArtifactOut
from service.schemas.sequences import SequenceCreate, SequenceCreated, SequenceOut, SequenceSummary

router = APIRouter(prefix=f"{API_PREFIX}/sequences", tags=["sequences"])


@router.post("", status_code=status.HTTP_202_ACCEPTED, response_model=SequenceCreated)
def create_sequence(
    body: SequenceCreate, stores: StoresDep, _: UserDep, key: OptionalKey
) -> Response:
    """Submit a lifelong sequence; follow it at ``Location``.

    Its tasks are learned in order, each transferring from the most similar entry of the
    (growing) knowledge base.
    """
    sequence, replayed = stores.sequences.create(body, key)
    return created(sequence, f"/api/v1/sequences/{sequence.id}", replayed, status.HTTP_202_ACCEPTED)


NameFilter = Annotated[
    str | None,
    Query(
        max_length=200,
        description="Only sequences whose name contains this text, ignoring case "
        "(`%` and `_` match themselves).",
    ),
]


@router.get("", response_model=Page[SequenceSummary])
def list_sequences(
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
    status: JobStatus | None = None,
    name: NameFilter = None,
) -> Response:
    """Sequences in submission order, each with its steps' totals (tasks, progress, Eq. 6.1).

    A thread runs it: a page's totals take a few grouped queries over all of its steps.
    """
    return json_body(stores.sequences.page(limit, cursor, status, name))


@router.get("/{sequence_id}", response_model=SequenceOut)
async def get_sequence(sequence_id: IdPath, stores: StoresDep, _: PrincipalDep) -> Response:
    """A sequence: status, and per step the chosen entry, similarity row and results."""
    return json_body(stores.sequences.get(sequence_id))


@router.post(
    "/{sequence_id}/cancel", status_code=status.HTTP_202_ACCEPTED, response_model=SequenceOut
)
def cancel_sequence(sequence_id: IdPath, stores: StoresDep, _: UserDep) -> Response:
    """Stop the running step's jobs.

    Unfinished steps become ``cancelled``; finished ones and their entries stay.
    """
    return json_body(stores.sequences.cancel(sequence_id), status.HTTP_202_ACCEPTED)


@router.delete("/{sequence_id}", status_code=status.HTTP_204_NO_CONTENT)
def delete_sequence(sequence_id: IdPath, stores: StoresDep, _: UserDep) -> Response:
    """Delete a finished sequence with its jobs, runs and matrix (its entries stay)."""
    stores.sequences.delete(sequence_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get("/{sequence_id}/figures", response_model=dict[str, ArtifactOut])
def list_figures(sequence_id: IdPath, stores: StoresDep, _: PrincipalDep) -> Response:
    """The sequence's figures by name (``similarity``, ``ratios``, ``curves-<step>``)."""
    figures = stores.sequences.figures(sequence_id)
    return Response(
        json.dumps({name: a.model_dump(mode="json") for name, a in figures.items()}),
        media_type="application/json",
    )


@router.get(
    "/{sequence_id}/figures/{name}",
    response_class=StreamingResponse,
    responses={200: {"content": {"image/png": {}}}},
)
def get_figure(
    sequence_id: IdPath, name: str, stores: StoresDep, _: PrincipalDep
) -> StreamingResponse:
    """One figure as PNG: the heatmap, the Eq. 6.1 bars, or a step's learning curves."""
    figure = stores.sequences.figures(sequence_id).get(name.removesuffix(".png"))
    if figure is None:
        raise NotFound(f"figure of sequence {sequence_id}", repr(name))
    _artifact, chunks = stores.artifacts.content(figure.id)
    return StreamingResponse(chunks, media_type="image/png")
