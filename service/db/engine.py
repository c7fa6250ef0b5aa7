"""Engines and session factories for SQLite (embedded default) and PostgreSQL.

SQLite gets WAL, foreign keys and a busy timeout, and SQLAlchemy (not pysqlite) emits
``BEGIN``: plain ``BEGIN`` for reads, ``BEGIN IMMEDIATE`` for writes, so two writers queue on
the lock instead of one failing with "database is locked" when it upgrades a read.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import Connection, make_url
from sqlalchemy.orm import Session, sessionmaker

SQLITE_BUSY_TIMEOUT_MS = 30_000


DEFAULT_POOL_SIZE = 40  # anyio's thread pool runs up to 40 sync handlers at once


def make_engine(url: str, pool_size: int = DEFAULT_POOL_SIZE, **kwargs: Any) -> Engine:
    """Create an engine for ``url``; SQLite files get their folder created and WAL mode.

    The pool keeps ``pool_size`` connections open (as many as handlers can run at once), so
    a burst of requests does not open and close connections (and, on SQLite, rerun the
    PRAGMAs) on every request.
    """
    parsed = make_url(url)
    kwargs.setdefault("pool_size", pool_size)
    kwargs.setdefault("max_overflow", 10)
    if parsed.get_backend_name() != "sqlite":
        kwargs.setdefault("pool_pre_ping", False)
        return create_engine(url, **kwargs)
    if parsed.database and parsed.database != ":memory:":
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    kwargs.setdefault("connect_args", {"check_same_thread": False, "timeout": 30})
    engine = create_engine(url, **kwargs)
    event.listen(engine, "connect", _configure_sqlite_connection)
    event.listen(engine, "begin", _begin_sqlite_transaction)
    return engine


def _configure_sqlite_connection(dbapi_connection: Any, _record: Any) -> None:
    dbapi_connection.isolation_level = None  # SQLAlchemy emits BEGIN itself (below)
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
    cursor.close()


def _begin_sqlite_transaction(connection: Connection) -> None:
    options = connection.get_execution_options()
    if options.get("isolation_level") == "AUTOCOMMIT":
        return  # reads: each statement is its own snapshot
    connection.exec_driver_sql(f"BEGIN {options.get('sqlite_begin', 'DEFERRED')}")


class SessionFactories:
    """Read and write session makers over one engine.

    Writes are transactions (``BEGIN IMMEDIATE`` on SQLite). Reads run in autocommit: no
    ``BEGIN``/``COMMIT`` round trips, each statement reading a committed snapshot, which is
    what every read of the service needs (a page, a job, a matrix assembled in one query).
    """

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self.read_engine = engine.execution_options(isolation_level="AUTOCOMMIT")
        self.read: sessionmaker[Session] = sessionmaker(self.read_engine, expire_on_commit=False)
        self.write: sessionmaker[Session] = sessionmaker(
            engine.execution_options(sqlite_begin="IMMEDIATE"), expire_on_commit=False
        )
