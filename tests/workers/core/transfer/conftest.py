from pathlib import Path

import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.models import ModelConfig
from workers.core.sac import SACConfig, SACTrainer


def build_kb(directory: Path, tasks: list[TaskSpec], steps: int = 500) -> KnowledgeBase:
    kb = KnowledgeBase(directory)
    for i, task in enumerate(tasks):
        trainer = SACTrainer(task, [100 + i], SACConfig(eval_every=steps, eval_episodes=1))
        trainer.train(steps)
        kb.add(
            trainer.dataset(0),
            trainer.policy(0),
            task,
            trainer.env_info,
            float(trainer.curve.mean_returns()[-1, 0]),
            ModelConfig(epochs=3),
        )
        trainer.close()
    return kb


@pytest.fixture(scope="session")
def pendulum_kb(tmp_path_factory: pytest.TempPathFactory) -> KnowledgeBase:
    torch.set_num_threads(1)
    return build_kb(
        tmp_path_factory.mktemp("kb"),
        [
            TaskSpec("InvertedPendulum-v5", reward="dense"),
            TaskSpec("InvertedDoublePendulum-v5"),
        ],
    )
