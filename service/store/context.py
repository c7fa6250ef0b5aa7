"""What every store shares: session factories, the job dispatcher and the settings."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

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

    @contextmanager
    def reading(self) -> Iterator[Session]:
        """A read-only transaction."""
        with self.sessions.read() as session, session.begin():
            yield session

    @contextmanager
    def writing(self) -> Iterator[Session]:
        """A write transaction (``BEGIN IMMEDIATE`` on SQLite), committed on success."""
        with self.sessions.write() as session, session.begin():
            yield session
