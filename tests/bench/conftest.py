"""Shared fixtures of the benchmark tests."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.models import ModelConfig
from workers.core.sac import SACConfig, SACTrainer


@pytest.fixture(scope="module")
def kb_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A knowledge base of one InvertedPendulum (dense) entry: 400 SAC steps, seed 1."""
    torch.set_num_threads(1)
    path = tmp_path_factory.mktemp("kb")
    trainer = SACTrainer(TaskSpec("InvertedPendulum-v5", reward="dense"), [1], SACConfig())
    trainer.train(400)
    KnowledgeBase(path).add(
        trainer.dataset(0), trainer.policy(0), trainer.task, trainer.env_info, None,
        ModelConfig(epochs=1),
    )  # fmt: skip
    trainer.close()
    return path
