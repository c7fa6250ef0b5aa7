"""``/api/v1/knowledge-bases`` and their entries."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from contract.common import Page
from service.api.constants import API_PREFIX
from service.api.deps import (
    DEFAULT_PAGE,
    Cursor,
    IdPath,
    Limit,
    OptionalKey,
    PrincipalDep,
    StoresDep,
    UserDep,
)
from service.api.responses import created, json_body
from service.schemas.knowledge import EntryOut, KnowledgeBaseCreate, KnowledgeBaseOut, LineageOut

router = APIRouter(prefix=f"{API_PREFIX}/knowledge-bases", tags=["knowledge bases"])


@router.post("", status_code=status.HTTP_201_CREATED, response_model=KnowledgeBaseOut)
def create_knowledge_base(
    body: KnowledgeBaseCreate, stores: StoresDep, _: UserDep, key: OptionalKey
) -> Response:
    """A new, empty knowledge base (fill it with ``train`` jobs or a sequence)."""
    kb, replayed = stores.knowledge.create(body, key)
    return created(kb, f"/api/v1/knowledge-bases/{kb.id}", replayed)


@router.get("", response_model=Page[KnowledgeBaseOut])
async def list_knowledge_bases(
    stores: StoresDep, _: PrincipalDep, limit: Limit = DEFAULT_PAGE, cursor: Cursor = None
) -> Response:
    """Knowledge bases in creation order."""
    return json_body(stores.knowledge.page(limit, cursor))


@router.get("/{knowledge_base_id}", response_model=KnowledgeBaseOut)
async def get_knowledge_base(
    knowledge_base_id: IdPath, stores: StoresDep, _: PrincipalDep
) -> Response:
    """One knowledge base."""
    return json_body(stores.knowledge.get(knowledge_base_id))


@router.delete("/{knowledge_base_id}", status_code=status.HTTP_204_NO_CONTENT)
def delete_knowledge_base(knowledge_base_id: IdPath, stores: StoresDep, _: UserDep) -> Response:
    """Delete a knowledge base and its entries (409 while sequences refer to it)."""
    stores.knowledge.delete(knowledge_base_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.get("/{knowledge_base_id}/lineage", response_model=LineageOut)
def get_lineage(knowledge_base_id: IdPath, stores: StoresDep, _: PrincipalDep) -> Response:
    """The transfer graph: every entry, and an edge per step that transferred from one.

    A thread runs it: it reads the whole knowledge base.
    """
    return json_body(stores.knowledge.lineage(knowledge_base_id))


@router.get("/{knowledge_base_id}/entries", response_model=Page[EntryOut])
def list_entries(
    knowledge_base_id: IdPath,
    stores: StoresDep,
    _: PrincipalDep,
    limit: Limit = DEFAULT_PAGE,
    cursor: Cursor = None,
) -> Response:
    """Entries in the order they were consolidated, with their task, lineage and forgetting.

    A thread runs it: the forgetting records are read from the metrics of every finished step
    of the knowledge base's sequences.
    """
    return json_body(stores.knowledge.entries(knowledge_base_id, limit, cursor))


@router.get("/{knowledge_base_id}/entries/{entry_id}", response_model=EntryOut)
def get_entry(
    knowledge_base_id: IdPath, entry_id: IdPath, stores: StoresDep, _: PrincipalDep
) -> Response:
    """One entry, with its task, lineage and forgetting records (as in the list)."""
    return json_body(stores.knowledge.entry(knowledge_base_id, entry_id))


@router.delete("/{knowledge_base_id}/entries/{entry_id}", status_code=status.HTTP_204_NO_CONTENT)
def delete_entry(
    knowledge_base_id: IdPath, entry_id: IdPath, stores: StoresDep, _: UserDep
) -> Response:
    """Delete one entry (409 while a sequence runs on this knowledge base)."""
    stores.knowledge.delete_entry(knowledge_base_id, entry_id)
    return Response(status_code=status.HTTP_204_NO_CONTENT)
