"""``/api/v1/tasks``."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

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
from service.schemas.tasks import TaskCreate, TaskOut

router = APIRouter(prefix=f"{API_PREFIX}/tasks", tags=["tasks"])


@router.post("", status_code=status.HTTP_201_CREATED, response_model=TaskOut)
def create_task(body: TaskCreate, stores: StoresDep, _: UserDep, key: OptionalKey) -> Response:
    """Register a task; a worker then probes its spaces (``status`` goes ``probing → ready``).

    Any registered Gymnasium id is accepted (``module:EnvId`` imports a third-party module on
    the worker); an unknown id or a kwarg of the wrong type is a 422 naming the field.
    """
    task, replayed = stores.tasks.create(body, key)
    return created(task, f"/api/v1/tasks/{task.id}", replayed)


@router.get("", response_model=Page[TaskOut])
async def list_tasks(
    stores: StoresDep, _: PrincipalDep, limit: Limit = DEFAULT_PAGE, cursor: Cursor = None
) -> Response:
    """Tasks in the order they were registered."""
    return json_body(stores.tasks.page(limit, cursor))


@router.get("/{task_id}", response_model=TaskOut)
async def get_task(task_id: IdPath, stores: StoresDep, _: PrincipalDep) -> Response:
    """One task, with its probed spaces once ready."""
    return json_body(stores.tasks.get(task_id))


@router.delete("/{task_id}", status_code=status.HTTP_204_NO_CONTENT)
def delete_task(task_id: IdPath, stores: StoresDep, _: UserDep) -> Response:
    """Delete a task no entry or sequence uses (409 otherwise)."""
    stores.tasks.delete(task_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
