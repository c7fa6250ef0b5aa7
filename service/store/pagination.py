"""Cursor pagination in id order: the cursor is the opaque form of the last id returned."""

from __future__ import annotations

import base64
import binascii
import json
from typing import Any, TypeVar

from sqlalchemy import Select
from sqlalchemy.orm import InstrumentedAttribute, Session

from contract.common import MAX_ID
from service.errors import InvalidInput

T = TypeVar("T")

DEFAULT_LIMIT = 50
MAX_LIMIT = 500


def encode_cursor(last: int, name: str = "after") -> str:
    """The cursor that continues after ``last`` (an id, or a step under ``name``)."""
    raw = json.dumps({name: last}, separators=(",", ":")).encode()
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def decode_cursor(cursor: str, name: str = "after", upper: int = MAX_ID) -> int:
    """What a cursor continues after, in ``[0, upper]``; anything else is a 422 on ``cursor``."""
    try:
        padded = cursor + "=" * (-len(cursor) % 4)
        after = json.loads(base64.urlsafe_b64decode(padded.encode()))[name]
    except (binascii.Error, ValueError, KeyError, TypeError) as exc:
        raise InvalidInput("cursor", "not a cursor this service returned") from exc
    if isinstance(after, bool) or not isinstance(after, int) or not 0 <= after <= upper:
        raise InvalidInput("cursor", "not a cursor this service returned")
    return after


def paginate(
    session: Session,
    statement: Select[Any],
    id_column: InstrumentedAttribute[int],
    limit: int,
    cursor: str | None,
) -> tuple[list[Any], str | None]:
    """One page of ``statement`` (whose rows are ORM objects) in ``id_column`` order."""
    if cursor is not None:
        statement = statement.where(id_column > decode_cursor(cursor))
    rows = list(session.scalars(statement.order_by(id_column).limit(limit + 1)))
    if len(rows) <= limit:
        return rows, None
    rows = rows[:limit]
    return rows, encode_cursor(getattr(rows[-1], id_column.key))
