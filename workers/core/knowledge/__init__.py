"""The knowledge base: stored tasks (policy, dataset, neighbour index, source models)."""

from workers.core.knowledge.base import KnowledgeBase, KnowledgeEntry, train_source_models
from workers.core.knowledge.prepared import PreparedData, prepare

__all__ = ["KnowledgeBase", "KnowledgeEntry", "PreparedData", "prepare", "train_source_models"]
