"""``/api/v1/baselines``: scratch baselines kept for reuse (workers store them)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query, Response, status

from contract.baselines import BaselineCreate, BaselineOut
from contract.common import Page
from service.api.constants import API_PREFIX
from service.api.deps import (
    DEFAULT_PAGE,
    Cursor,
    Limit,
    PrincipalDep,
    StoresDep,
    UserDep,
    WorkerDep,
)
from service.api.responses import json_body

router = APIRouter(prefix=API_PREFIX, tags=["baselines"])

KeyPath = Annotated[
    str, Path(pattern=r"^[0-9a-f]{64}$", description="A baseline's key (64 hex digits).")
]
EnvFilter = Annotated[
    str | None, Query(min_length=1, max_length=200, description="Only this environment's.")
]


@router.get("/baselines", response_model=Page[BaselineOut])
def list_baselines(
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
    env_id: EnvFilter = None,
) -> Response:
    """Stored scratch baselines, oldest first (``?env_id=`` filters)."""
    return json_body(stores.baselines.page(limit, cursor, env_id))


@router.get("/baselines/{key}", response_model=BaselineOut)
def get_baseline(key: KeyPath, stores: StoresDep, _: PrincipalDep) -> Response:
    """One stored baseline: its inputs, curves and where it was trained."""
    return json_body(stores.baselines.get(key))


@router.delete("/baselines/{key}", status_code=status.HTTP_204_NO_CONTENT)
def delete_baseline(key: KeyPath, stores: StoresDep, _: UserDep) -> Response:
    """Forget a baseline: the next step with this key trains it again (steps keep theirs)."""
    stores.baselines.delete(key)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.put(
    "/worker/baselines/{key}", status_code=status.HTTP_201_CREATED, response_model=BaselineOut
)
def put_baseline(key: KeyPath, body: BaselineCreate, stores: StoresDep, _: WorkerDep) -> Response:
    """Keep a trained baseline (201; 200 with the stored one if the key existed).

    The key must be the SHA-256 of ``inputs`` (``contract.baselines.baseline_key``): a 422
    otherwise.
    """
    baseline, existed = stores.baselines.put(key, body)
    code = status.HTTP_200_OK if existed else status.HTTP_201_CREATED
    return json_body(baseline, code, {"Location": f"/api/v1/baselines/{key}"})
