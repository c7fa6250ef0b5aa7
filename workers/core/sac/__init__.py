"""Soft Actor-Critic with batched seeds and SimKnoT's hooks (behaviour policy, FBO, dataset)."""

from workers.core.sac.agent import SACAgent, UpdateStats, polyak_update, soft_bellman_target
from workers.core.sac.config import SACConfig
from workers.core.sac.curve import LearningCurve
from workers.core.sac.events import (
    BehaviourPolicy,
    Callback,
    EpisodeEvent,
    EvaluationEvent,
    ProgressEvent,
    TrainingEvent,
)
from workers.core.sac.policy import GaussianPolicy, PolicyConfig
from workers.core.sac.trainer import SACTrainer, SegmentResult, UnsupportedTaskError

__all__ = [
    "BehaviourPolicy",
    "Callback",
    "EpisodeEvent",
    "EvaluationEvent",
    "GaussianPolicy",
    "LearningCurve",
    "PolicyConfig",
    "ProgressEvent",
    "SACAgent",
    "SACConfig",
    "SACTrainer",
    "SegmentResult",
    "TrainingEvent",
    "UnsupportedTaskError",
    "UpdateStats",
    "polyak_update",
    "soft_bellman_target",
]
