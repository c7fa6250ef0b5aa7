"""Alembic environment: runs revisions against the URL ``service.db.migrate`` configured."""

from __future__ import annotations

from typing import Any

from alembic import context
from sqlalchemy import text

import service.db.models  # noqa: F401  (registers every table on the metadata)
from service.db.base import Base
from service.db.engine import make_engine
from service.settings import Settings

config = context.config
target_metadata = Base.metadata


def _url() -> str:
    url = config.get_main_option("sqlalchemy.url")
    return url or Settings().resolved_database_url()


def run_migrations_offline() -> None:
    """Emit SQL to stdout (``alembic upgrade head --sql``)."""
    context.configure(
        url=_url(), target_metadata=target_metadata, literal_binds=True, render_as_batch=True
    )
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    """Apply revisions on a live connection (one given by the caller, or a new engine)."""
    connection = config.attributes.get("connection")
    if connection is not None:
        _run(connection)
        return
    engine = make_engine(_url())
    try:
        with engine.connect() as connection:
            if connection.dialect.name == "sqlite":
                _run_without_foreign_keys(connection)
            else:
                _run(connection)
    finally:
        engine.dispose()


def _run_without_foreign_keys(connection: Any) -> None:
    """Run the revisions on SQLite with foreign keys off, and check them before committing.

    Copying a table (batch mode) drops the original, which under ``PRAGMA foreign_keys=ON``
    would cascade-delete or null the rows that point at it. The pragma only takes effect
    outside a transaction, so it is set on the raw connection before Alembic begins one.
    """
    raw = connection.connection.dbapi_connection
    raw.execute("PRAGMA foreign_keys=OFF")
    try:
        _run(connection, check_foreign_keys=True)
    finally:
        raw.execute("PRAGMA foreign_keys=ON")


def _run(connection: Any, check_foreign_keys: bool = False) -> None:
    context.configure(
        connection=connection,
        target_metadata=target_metadata,
        render_as_batch=True,  # SQLite can only ALTER through table copies
        compare_type=True,
    )
    with context.begin_transaction():
        context.run_migrations()
        if check_foreign_keys:
            broken = connection.execute(text("PRAGMA foreign_key_check")).fetchall()
            if broken:
                raise RuntimeError(f"migrations left rows with broken foreign keys: {broken[:5]}")


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
