"""The embedded broker: kombu's SQLAlchemy transport, polled every 50 ms, safe to share.

kombu hands ``broker_transport_options`` straight to ``create_engine``, so the poll interval
cannot go there; a transport subclass sets it instead (the default, 1 s, would add up to a
second to every job start).

kombu creates a queue's row on first use and guards that with a thread lock, which orders
the threads of one process only. Two workers starting together on a fresh broker both read
"no such queue", both insert it, and the loser's UNIQUE violation crashed it at start-up
(two ``simknot worker`` processes started at once on one data directory). The channel here
lets the loser roll back and use the winner's row.
"""

from __future__ import annotations

from typing import Any

from kombu.transport.sqlalchemy import Channel as SQLAlchemyChannel
from kombu.transport.sqlalchemy import Transport as SQLAlchemyTransport
from sqlalchemy.exc import IntegrityError

SQLA_PREFIX = "sqla+"


class SharedQueueChannel(SQLAlchemyChannel):
    """kombu's SQLAlchemy channel, with queue creation safe across processes."""

    def _get_or_create(self, queue: str) -> Any:
        """The queue's row, created if missing; another process creating it first is fine."""
        try:
            return super()._get_or_create(queue)  # type: ignore[no-untyped-call]
        except IntegrityError:  # another process inserted the same name between read and write
            self.session.rollback()
            row = self.session.query(self.queue_cls).filter(self.queue_cls.name == queue).first()
            if row is None:  # the violation was something else: let kombu report it
                raise
            return row


class FastPollingSQLTransport(SQLAlchemyTransport):
    """kombu's SQLAlchemy transport with a 50 ms poll and :class:`SharedQueueChannel`."""

    Channel = SharedQueueChannel
    polling_interval = 0.05


def broker_options(url: str) -> dict[str, Any]:
    """Celery settings for ``url``: the fast-polling transport for ``sqla+`` URLs."""
    if url.startswith(SQLA_PREFIX):
        return {"broker_url": url[len(SQLA_PREFIX) :], "broker_transport": FastPollingSQLTransport}
    return {"broker_url": url}
