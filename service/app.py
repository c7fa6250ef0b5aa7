"""The FastAPI application factory: ``uvicorn --factory service.app:create_app``.

Nothing happens at import time. ``create_app`` wires settings, engine, dispatcher, artifact
storage and stores; the lifespan applies migrations (embedded default), makes sure the
tokens exist, and runs the reaper loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager, asynccontextmanager

import anyio
from fastapi import FastAPI
from fastapi.routing import APIRoute
from sqlalchemy import Engine
from starlette.concurrency import run_in_threadpool

from service.api.deps import Stores
from service.api.limits import BodyLimitMiddleware
from service.api.offloop import add_body_schemas
from service.api.problems import install_problem_handlers
from service.api.routes import (
    artifacts,
    baselines,
    curves,
    health,
    jobs,
    knowledge_bases,
    me,
    runs,
    sequences,
    similarity,
    tasks,
    worker_jobs,
    worker_results,
)
from service.artifact_storage import ArtifactStorage, storage_from_url
from service.auth import TokenStore, bootstrap_tokens
from service.datadir import secure_data_dir
from service.db.engine import SessionFactories, make_engine
from service.db.migrate import upgrade
from service.jobs.dispatch import CeleryDispatcher, Dispatcher
from service.observability import JobsCollector, Metrics, MetricsMiddleware
from service.settings import Settings
from service.store.artifacts import ArtifactStore
from service.store.baselines import BaselineStore
from service.store.context import StoreContext
from service.store.jobs import JobStore
from service.store.knowledge import KnowledgeStore
from service.store.runs import RunStore
from service.store.sequences import SequenceStore
from service.store.similarity import SimilarityStore
from service.store.tasks import TaskStore
from service.ui import routes as ui

log = logging.getLogger(__name__)

DESCRIPTION = """\
SimKnoT learns RL tasks in sequence with SAC, keeps what it learned in a knowledge base,
measures how similar a new task is to every entry (Reward-Based Alignment + dynamics
similarity, even across state and action spaces) and transfers from the most similar one.

Everything under `/api/v1` needs `Authorization: Bearer <token>`: user tokens submit and read;
worker tokens post job state and results under `/api/v1/worker`. Errors are
`application/problem+json` (RFC 9457). Lists take `?limit=` (≤ 500) and `?cursor=`.
Creates accept an `Idempotency-Key` header (required on worker creates).
"""


def build_stores(ctx: StoreContext, storage: ArtifactStorage) -> Stores:
    """Every store over one context."""
    return Stores(
        tasks=TaskStore(ctx),
        knowledge=KnowledgeStore(ctx),
        sequences=SequenceStore(ctx),
        jobs=JobStore(ctx),
        runs=RunStore(ctx),
        similarity=SimilarityStore(ctx),
        artifacts=ArtifactStore(ctx, storage),
        baselines=BaselineStore(ctx),
        tokens=TokenStore(ctx),
        settings=ctx.settings,
    )


async def _reaper_loop(stores: Stores, interval: float) -> None:
    while True:
        await asyncio.sleep(interval)
        try:
            outcome = await run_in_threadpool(stores.jobs.reap)
            if any(outcome.values()):
                log.info("reaper: %s", outcome)
        except Exception:  # keep reaping after a transient database error
            log.exception("reaper pass failed")


RESOURCE_MODULES = (
    tasks, knowledge_bases, sequences, jobs, runs, curves, similarity, artifacts, baselines,
    worker_jobs, worker_results, me,
)  # fmt: skip
"""One router per resource; each carries its full prefix, so route templates are whole."""


def create_app(
    settings: Settings | None = None,
    dispatcher: Dispatcher | None = None,
    storage: ArtifactStorage | None = None,
) -> FastAPI:
    """Build the app.

    Args:
        settings: Defaults to ``Settings()`` (``SIMKNOT_*`` environment variables).
        dispatcher: Defaults to Celery on ``settings``' broker.
        storage: Defaults to ``settings``' artifact store.
    """
    settings = settings or Settings()
    secure_data_dir(settings)  # embedded SQLite files 0600 before anything opens them
    engine = make_engine(settings.resolved_database_url(), settings.database_pool_size)
    sessions = SessionFactories(engine)
    dispatcher = dispatcher or CeleryDispatcher(settings.resolved_broker_url())
    storage = storage or storage_from_url(
        settings.resolved_artifact_url(), settings.s3_endpoint_url
    )
    ctx = StoreContext(sessions=sessions, dispatcher=dispatcher, settings=settings)
    stores = build_stores(ctx, storage)
    metrics = Metrics()
    metrics.add_jobs_collector(
        JobsCollector(stores.jobs.counts_by_status, stores.jobs.queue_depths)
    )
    app = FastAPI(
        title="SimKnoT",
        version="0.1.0",
        description=DESCRIPTION,
        lifespan=_lifespan(settings, stores, dispatcher, engine),
    )
    app.state.settings = settings
    app.state.sessions = sessions
    app.state.dispatcher = dispatcher
    app.state.stores = stores
    app.state.metrics = metrics
    install_problem_handlers(app)
    add_body_schemas(app)
    _add_routes(app)
    app.add_middleware(
        BodyLimitMiddleware,
        max_body=settings.max_body_bytes,
        max_upload=settings.max_artifact_bytes,
    )
    app.add_middleware(MetricsMiddleware, metrics=metrics)
    return app


def _add_routes(app: FastAPI) -> None:
    """Every resource's router and the health routes (``route_methods``: for 405 answers)."""
    for module in RESOURCE_MODULES:
        app.include_router(module.router)
    app.include_router(health.router)
    app.mount("/ui/static", ui.static_files(), name="ui-static")
    app.include_router(ui.router)
    app.state.route_methods = [
        (route.path_regex, route.methods or set())
        for module in (*RESOURCE_MODULES, health, ui)
        for route in module.router.routes
        if isinstance(route, APIRoute)
    ]


def _lifespan(
    settings: Settings, stores: Stores, dispatcher: Dispatcher, engine: Engine
) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """Start: migrate, bootstrap tokens, start the reaper. Stop: the reaper, then the pools."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # Fewer handler threads than anyio's 40: with the GIL, dozens of runnable threads
        # convoy on it and every request waits; a few keep the core busy with less waiting.
        anyio.to_thread.current_default_thread_limiter().total_tokens = settings.handler_threads
        if settings.migrate_on_start:
            await run_in_threadpool(upgrade, settings.resolved_database_url())
        if settings.auth_enabled and settings.bootstrap_tokens:
            where = await run_in_threadpool(bootstrap_tokens, stores.tokens, settings.data_dir)
            for role, path in where.items():
                log.info("%s token: %s", role, path or "from the environment")
        # Startup objects (routes, schemas, SQL) live as long as the process: keep the cyclic
        # GC from rescanning them, which shows up as latency spikes under load.
        gc.collect()
        gc.freeze()
        reaper = None
        if settings.run_reaper:
            reaper = asyncio.create_task(_reaper_loop(stores, settings.reaper_interval_seconds))
        try:
            yield
        finally:
            if reaper is not None:
                reaper.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await reaper
            dispatcher.close()
            engine.dispose()

    return lifespan
