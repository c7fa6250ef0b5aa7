"""What every store shares: session factories, the job dispatcher and the settings."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from sqlalchemy import Connection
from sqlalchemy.orm import Session

from service.db.engine import SessionFactories
from service.jobs.dispatch import Dispatcher
from service.settings import Settings


@dataclass
class StoreContext:
    """Sessions, dispatcher and settings of one app."""

    sessions: SessionFactories
    dispatcher: Dispatcher
    settings: Settings
    _write_lock: threading.Lock | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        # SQLite has one writer at a time; queueing this process's writers on a lock serves
        # them in turn instead of leaving them to SQLite's busy-wait sleeps (long tails).
        if self.sessions.engine.dialect.name == "sqlite":
            self._write_lock = threading.Lock()

    @contextmanager
    def reading(self) -> Iterator[Session]:
        """A read-only transaction."""
        with self.sessions.read() as session, session.begin():
            yield session

    @contextmanager
    def connection(self) -> Iterator[Connection]:
        """A bare autocommit connection, for the hottest reads (no ORM session at all)."""
        with self.sessions.read_engine.connect() as connection:
            yield connection

    @contextmanager
    def writing(self) -> Iterator[Session]:
        """A write transaction (``BEGIN IMMEDIATE`` on SQLite), committed on success."""
        lock = self._write_lock or contextlib.nullcontext()
        with lock, self.sessions.write() as session, session.begin():
            yield session
