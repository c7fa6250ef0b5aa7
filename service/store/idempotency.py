"""``Idempotency-Key`` handling: a replayed create returns what the first one made."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from service.db.models import IdempotencyRecord
from service.errors import InvalidInput


@dataclass(frozen=True)
class IdempotencyKey:
    """A client's key, scoped to who sent it.

    All worker tokens share the ``worker`` scope, so a job redelivered to another worker still
    replays.
    """

    scope: str
    key: str


def request_hash(body: Any) -> str:
    """A stable fingerprint of a request body."""
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def find_replay(
    session: Session, key: IdempotencyKey | None, resource_type: str, fingerprint: str
) -> int | None:
    """The id made by an earlier request with this key, or ``None`` if there was none.

    Raises:
        InvalidInput: the key was used before for a different request.
    """
    if key is None:
        return None
    record = session.get(IdempotencyRecord, (key.scope, key.key))
    if record is None:
        return None
    if record.resource_type != resource_type or record.request_hash != fingerprint:
        raise InvalidInput("Idempotency-Key", "this key was already used for a different request")
    return record.resource_id


def remember(
    session: Session,
    key: IdempotencyKey | None,
    resource_type: str,
    fingerprint: str,
    resource_id: int,
) -> None:
    """Record what a keyed request made (in the same transaction as the resource)."""
    if key is not None:
        session.add(
            IdempotencyRecord(
                scope=key.scope,
                key=key.key,
                request_hash=fingerprint,
                resource_type=resource_type,
                resource_id=resource_id,
            )
        )
