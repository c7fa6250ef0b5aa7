"""The embedded broker's channel survives two processes creating the same queue at once."""

from __future__ import annotations

from pathlib import Path

import pytest
from kombu import Connection
from kombu.transport.sqlalchemy import Transport as KombuSQLAlchemyTransport
from sqlalchemy import create_engine, event, func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from workers.broker import FastPollingSQLTransport


@pytest.fixture
def broker_database(tmp_path: Path) -> str:
    """A fresh embedded broker: a SQLite file with no queues yet."""
    return f"sqlite:///{tmp_path / 'broker.sqlite'}"


def _declare_while_another_process_declares(transport: type, url: str, queue: str) -> int:
    """Declare ``queue`` on a channel while a second connection inserts it first; rows after.

    The second connection commits the same queue right before the channel writes its own row:
    the interleaving of two workers starting together on a fresh broker, made deterministic.
    """
    with Connection(url, transport=transport) as connection:
        channel = connection.channel()
        session: Session = channel.session
        table = channel.queue_cls.__table__
        other = create_engine(url)

        @event.listens_for(session, "before_flush", once=True)
        def another_process_wins(*_: object) -> None:
            with other.begin() as race:
                race.execute(table.insert().values(name=queue))

        channel._new_queue(queue)
        with other.connect() as check:
            rows = check.execute(select(func.count()).where(table.c.name == queue)).scalar_one()
        other.dispose()
        channel.close()
        return int(rows)


def test_a_queue_created_by_another_process_meanwhile_is_used(broker_database: str) -> None:
    rows = _declare_while_another_process_declares(
        FastPollingSQLTransport, broker_database, "sequence"
    )
    assert rows == 1


def test_kombus_own_channel_crashes_in_that_interleaving(broker_database: str) -> None:
    """The reference: without the shared-queue channel the same steps raise (the CI crash)."""
    with pytest.raises(IntegrityError):
        _declare_while_another_process_declares(
            KombuSQLAlchemyTransport, broker_database, "sequence"
        )
