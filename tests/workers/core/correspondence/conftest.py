"""Real data of a stock task and of its twins, and the stock task's transition model."""

from dataclasses import dataclass

import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge.base import train_source_models
from workers.core.knowledge.prepared import PreparedData, prepare
from workers.core.models import ModelConfig
from workers.core.models.regression import Regressors
from workers.core.sac import SACConfig, SACTrainer

TWINS = "workers.core.envs.twins"
SOURCE_STEPS = 4000
TARGET_STEPS = 2000
"""The ``cpu`` budget's sampling phase on InvertedPendulum."""


@dataclass(frozen=True)
class TwinData:
    source: PreparedData
    models: Regressors
    targets: dict[str, PreparedData]


def sac_data(env_id: str, seed: int, steps: int) -> PreparedData:
    """What ``steps`` of SAC from scratch write (as a sampling phase does), normalised."""
    trainer = SACTrainer(TaskSpec(env_id), [seed], SACConfig(eval_every=10**9))
    try:
        trainer.train(steps)
        return prepare(trainer.dataset(0), index=False)
    finally:
        trainer.close()


@pytest.fixture(scope="session")
def pendulum_twins() -> TwinData:
    """InvertedPendulum's data and models, and its twins' data (other seeds)."""
    torch.set_num_threads(1)
    source = sac_data("InvertedPendulum-v5", 1, SOURCE_STEPS)
    models = train_source_models(source, ModelConfig(epochs=30), seed=0)
    targets = {
        variant: sac_data(f"{TWINS}:InvertedPendulum-{variant}-v0", 2 + i, TARGET_STEPS)
        for i, variant in enumerate(("shuffled", "padded", "duplicated"))
    }
    return TwinData(source, models, targets)
