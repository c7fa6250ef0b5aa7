"""Knowledge-base bodies."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import Field

from contract.common import Input, Name, Output


class KnowledgeBaseCreate(Input):
    """A new, empty knowledge base."""

    name: Name
    description: str = Field(default="", max_length=10_000)


class KnowledgeBaseOut(Output):
    """A knowledge base and how many entries it holds."""

    id: int
    name: str
    description: str
    n_entries: int = 0
    created_at: datetime


class EntryOut(Output):
    """One consolidated task. ``task_id`` is bookkeeping for people; selection never uses it."""

    id: int
    knowledge_base_id: int
    task_id: int
    kind: str
    n_transitions: int
    final_return: float | None
    policy_artifact_id: int | None
    dataset_artifact_id: int | None
    job_id: int | None
    metadata: dict[str, Any] = Field(validation_alias="meta")
    created_at: datetime
