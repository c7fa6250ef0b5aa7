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
    """A knowledge base, how many entries it holds and what they cost to keep and use."""

    id: int
    name: str
    description: str
    n_entries: int = 0
    n_stored_transitions: int = 0
    """Transitions its continuous entries keep (each at most the workers' bound)."""
    disk_bytes: int = 0
    """Bytes of the artifacts its entries refer to in the artifact store (policy, dataset,
    Q table and the entry bundle workers cache)."""
    memory_bytes: int = 0
    """Bytes a worker holds in RAM to use every entry as a source (prepared data, neighbour
    indices, models), as the workers measured it when they consolidated each entry."""
    created_at: datetime


class EntryStep(Output):
    """The sequence step that consolidated an entry."""

    sequence_id: int
    position: int


class EntryTransfer(Output):
    """A sequence step that transferred from an entry (its source)."""

    sequence_id: int
    position: int
    task_id: int
    task_name: str
    entry_id: int | None
    """The entry that step consolidated (``null`` until it has one)."""


class EntryForgetting(Output):
    """An entry's policy evaluated again after a step of a sequence (the forgetting check)."""

    sequence_id: int
    position: int
    """The step after which the entry was evaluated."""
    stored_return: float | None
    """The return stored with the entry."""
    current_return: float | None
    """The return it reached then."""
    change: float | None
    """``current_return - stored_return``."""


class EntryOut(Output):
    """One consolidated task. ``task_id`` is bookkeeping for people; selection never uses it.

    ``made_by``, ``transferred_into`` and ``forgetting`` are read from the steps of sequences
    on the entry's knowledge base (for a whole page at once).
    """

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
    task_name: str
    made_by: EntryStep | None
    """The step whose ``entry_id`` is this entry (``null``: not made by a sequence)."""
    transferred_into: list[EntryTransfer]
    """The steps whose ``source_entry_id`` is this entry, in (sequence, position) order."""
    forgetting: list[EntryForgetting]
    """Every forgetting record about this entry in finished steps, oldest step first."""


class LineageNode(Output):
    """An entry of a knowledge base, as a node of its transfer graph."""

    entry_id: int
    task_name: str
    final_return: float | None
    n_transitions: int


class LineageEdge(Output):
    """A step that transferred from ``source_entry_id`` (and consolidated ``entry_id``)."""

    source_entry_id: int
    sequence_id: int
    position: int
    entry_id: int | None


class LineageOut(Output):
    """The transfer graph of a knowledge base: its entries, and an edge per transfer."""

    knowledge_base_id: int
    nodes: list[LineageNode]
    edges: list[LineageEdge]
