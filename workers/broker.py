"""The embedded broker: kombu's SQLAlchemy transport, polled every 50 ms.

kombu hands ``broker_transport_options`` straight to ``create_engine``, so the poll interval
cannot go there; a transport subclass sets it instead (the default, 1 s, would add up to a
second to every job start).
"""

from __future__ import annotations

from typing import Any

from kombu.transport.sqlalchemy import Transport as SQLAlchemyTransport

SQLA_PREFIX = "sqla+"


class FastPollingSQLTransport(SQLAlchemyTransport):
    """kombu's SQLAlchemy transport with a 50 ms poll."""

    polling_interval = 0.05


def broker_options(url: str) -> dict[str, Any]:
    """Celery settings for ``url``: the fast-polling transport for ``sqla+`` URLs."""
    if url.startswith(SQLA_PREFIX):
        return {"broker_url": url[len(SQLA_PREFIX) :], "broker_transport": FastPollingSQLTransport}
    return {"broker_url": url}
