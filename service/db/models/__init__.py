"""ORM models, one module per resource; importing this package registers every table."""

from service.db.models.artifacts import Artifact
from service.db.models.auth import ApiToken, IdempotencyRecord
from service.db.models.baselines import ScratchBaseline
from service.db.models.jobs import Job, JobEvent
from service.db.models.knowledge import KnowledgeBase, KnowledgeBaseEntry
from service.db.models.runs import MetricPoint, MetricSeries, Run
from service.db.models.sequences import Sequence, SequenceStep
from service.db.models.similarity import SimilarityCell, SimilarityMatrix, SimilarityRow
from service.db.models.tasks import Task

__all__ = [
    "ApiToken",
    "Artifact",
    "IdempotencyRecord",
    "Job",
    "JobEvent",
    "KnowledgeBase",
    "KnowledgeBaseEntry",
    "MetricPoint",
    "MetricSeries",
    "Run",
    "ScratchBaseline",
    "Sequence",
    "SequenceStep",
    "SimilarityCell",
    "SimilarityMatrix",
    "SimilarityRow",
    "Task",
]
