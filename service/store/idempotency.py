"""``Idempotency-Key`` handling: a replayed create returns what the first one made."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from service.db.base import Base
from service.db.models import (
    Artifact,
    IdempotencyRecord,
    Job,
    KnowledgeBase,
    KnowledgeBaseEntry,
    Sequence,
    Task,
)
from service.errors import Conflict, InvalidInput

RESOURCES: dict[str, type[Base]] = {
    "task": Task,
    "job": Job,
    "artifact": Artifact,
    "knowledge_base": KnowledgeBase,
    "entry": KnowledgeBaseEntry,
    "sequence": Sequence,
}
"""The model of each ``resource_type`` a key can have made."""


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

    The id is checked to still name what the key made: the resource exists and is not younger
    than the record (ids are never reused, revision 0004, but a replay must not trust that).

    Raises:
        InvalidInput: the key was used before for a different request.
        Conflict: what the key made has been deleted since.
    """
    if key is None:
        return None
    record = session.get(IdempotencyRecord, (key.scope, key.key))
    if record is None:
        return None
    if record.resource_type != resource_type or record.request_hash != fingerprint:
        raise InvalidInput("Idempotency-Key", "this key was already used for a different request")
    made = session.get(RESOURCES[resource_type], record.resource_id)
    if made is None or made.created_at > record.created_at:  # type: ignore[attr-defined]
        raise Conflict(
            f"the {resource_type.replace('_', ' ')} this Idempotency-Key made "
            f"({record.resource_id}) has been deleted; send the request with a new key"
        )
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
