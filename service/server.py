"""Running the service: migrations, tokens, then uvicorn (``simknot api`` and ``serve``)."""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

from service.auth import Role, TokenStore, bootstrap_tokens
from service.datadir import private_dir, secure_data_dir
from service.db.engine import SessionFactories, make_engine
from service.db.migrate import current_revision, head_revision, upgrade
from service.jobs.dispatch import CeleryDispatcher
from service.settings import Settings
from service.store.context import StoreContext


def migrate(settings: Settings) -> tuple[str | None, str | None]:
    """``alembic upgrade head`` on the configured database; the revisions before and after.

    An embedded SQLite file is created mode 0600 first (see ``service.datadir``).
    """
    secure_data_dir(settings)
    url = settings.resolved_database_url()
    before = current_revision(url)
    upgrade(url)
    return before, head_revision()


def token_store(settings: Settings) -> tuple[TokenStore, Any]:
    """A token store on the configured database, and a function that closes it."""
    engine = make_engine(settings.resolved_database_url())
    dispatcher = CeleryDispatcher(settings.resolved_broker_url())

    def close() -> None:
        dispatcher.close()
        engine.dispose()

    return TokenStore(StoreContext(SessionFactories(engine), dispatcher, settings)), close


def prepare(settings: Settings) -> dict[Role, Path | None]:
    """Apply migrations and make sure the user and worker tokens exist (first start).

    Migrations are skipped when ``migrate_on_start`` is off (``simknot migrate`` runs apart).
    A data directory it creates is mode 0700, the SQLite files and token files 0600.

    Returns:
        Where each token's secret is (``None``: it came from the environment).

    Raises:
        TokenError: a given token is empty, too short or unprintable.
    """
    private_dir(settings.data_dir)
    secure_data_dir(settings)
    if settings.migrate_on_start:
        migrate(settings)
    tokens, close = token_store(settings)
    try:
        return bootstrap_tokens(tokens, settings.data_dir)
    finally:
        close()


def run(
    settings: Settings, host: str, port: int, log_level: str = "info", workers: int = 1
) -> None:
    """Serve the API with uvicorn until interrupted (migrations applied, tokens created).

    With ``workers`` > 1, uvicorn starts that many processes, each building the app from the
    ``SIMKNOT_*`` environment (``settings.data_dir`` is exported there first).
    """
    import uvicorn

    from service.app import create_app

    logging.basicConfig(level=log_level.upper(), format="%(levelname)s %(name)s: %(message)s")
    options: dict[str, Any] = {
        "host": host,
        "port": port,
        "log_level": log_level,
        "proxy_headers": True,
        "timeout_graceful_shutdown": 10,
    }
    if workers == 1:
        uvicorn.run(create_app(settings), **options)
        return
    os.environ["SIMKNOT_DATA_DIR"] = str(settings.data_dir)
    uvicorn.run("service.app:create_app", factory=True, workers=workers, **options)
