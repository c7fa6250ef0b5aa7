"""FastAPI dependencies as ``Annotated`` aliases: the stores, the caller, paging, keys."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Header, Path, Query, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from contract.common import MAX_ID
from service.auth import Principal, TokenStore
from service.errors import Forbidden, InvalidInput, Unauthorized
from service.settings import Settings
from service.store.artifacts import ArtifactStore
from service.store.baselines import BaselineStore
from service.store.idempotency import IdempotencyKey
from service.store.jobs import JobStore
from service.store.knowledge import KnowledgeStore
from service.store.pagination import DEFAULT_LIMIT, MAX_LIMIT
from service.store.runs import RunStore
from service.store.sequences import SequenceStore
from service.store.similarity import SimilarityStore
from service.store.tasks import TaskStore


@dataclass
class Stores:
    """Every store of one app (on ``app.state.stores``)."""

    tasks: TaskStore
    knowledge: KnowledgeStore
    sequences: SequenceStore
    jobs: JobStore
    runs: RunStore
    similarity: SimilarityStore
    artifacts: ArtifactStore
    baselines: BaselineStore
    tokens: TokenStore
    settings: Settings


async def get_stores(request: Request) -> Stores:
    """The app's stores."""
    stores: Stores = request.app.state.stores
    return stores


StoresDep = Annotated[Stores, Depends(get_stores)]

_bearer = HTTPBearer(auto_error=False, description="A user or worker token (see README).")
ANONYMOUS = Principal(token_id=0, name="anonymous (auth disabled)", role="user")


async def get_principal(
    stores: StoresDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> Principal:
    """The caller, from ``Authorization: Bearer <token>``; 401 without a known token.

    Async, like every dependency here, so a request costs one thread hop (its handler); only a
    token the cache does not hold is looked up in a worker thread.
    """
    if not stores.settings.auth_enabled:
        return ANONYMOUS
    if credentials is None or credentials.scheme.lower() != "bearer":
        raise Unauthorized("send Authorization: Bearer <token> (see <data-dir>/api-token)")
    cached = stores.tokens.cached(credentials.credentials)
    if cached is not None:
        return cached
    return await run_in_threadpool(stores.tokens.authenticate, credentials.credentials)


PrincipalDep = Annotated[Principal, Depends(get_principal)]


async def require_user(principal: PrincipalDep, stores: StoresDep) -> Principal:
    """Only user tokens create, cancel and delete."""
    if principal.role != "user":
        raise Forbidden("worker tokens cannot create, cancel or delete; use a user token")
    return principal


async def require_worker(principal: PrincipalDep, stores: StoresDep) -> Principal:
    """Only worker tokens post job state and results (any token when auth is off)."""
    if stores.settings.auth_enabled and principal.role != "worker":
        raise Forbidden("only worker tokens may post job state and results")
    return principal


UserDep = Annotated[Principal, Depends(require_user)]
WorkerDep = Annotated[Principal, Depends(require_worker)]

Limit = Annotated[int, Query(ge=1, le=MAX_LIMIT, description="Items per page.")]
IdPath = Annotated[int, Path(ge=1, le=MAX_ID, description="A resource id.")]
"""An id in a path: 1 to 2³¹ − 1 (larger ones are a 422, not a database error)."""
IdFilter = Annotated[int | None, Query(ge=1, le=MAX_ID, description="Only those of this id.")]
"""An id filter in a query string, bounded like :data:`IdPath`."""
Cursor = Annotated[str | None, Query(max_length=500, description="`next_cursor` of the last page.")]
DEFAULT_PAGE = DEFAULT_LIMIT

_KeyHeader = Annotated[
    str | None,
    Header(
        alias="Idempotency-Key",
        max_length=200,
        description="Replaying a create with the same key returns what the first one made.",
    ),
]


async def optional_key(principal: PrincipalDep, key: _KeyHeader = None) -> IdempotencyKey | None:
    """The request's idempotency key, scoped to the caller, if it sent one."""
    return IdempotencyKey(principal.idempotency_scope, key) if key else None


async def required_key(principal: PrincipalDep, key: _KeyHeader = None) -> IdempotencyKey:
    """Worker creates must carry a key, so a redelivered job stores its results once."""
    if not key:
        raise InvalidInput("Idempotency-Key", "worker creates need an Idempotency-Key header")
    return IdempotencyKey(principal.idempotency_scope, key)


OptionalKey = Annotated[IdempotencyKey | None, Depends(optional_key)]
RequiredKey = Annotated[IdempotencyKey, Depends(required_key)]
