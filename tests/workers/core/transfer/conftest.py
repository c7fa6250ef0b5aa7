from pathlib import Path

import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.models import ModelConfig
from workers.core.sac import SACConfig, SACTrainer


def build_kb(
    directory: Path, tasks: list[TaskSpec], steps: int = 500, critics: bool = True
) -> KnowledgeBase:
    """SAC ``steps`` per task, consolidated (with its Q critics unless ``critics`` is off)."""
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
            source_agent=trainer.source_agent(0) if critics else None,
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


@pytest.fixture(scope="session")
def ip_kb(tmp_path_factory: pytest.TempPathFactory) -> KnowledgeBase:
    """One InvertedPendulum (dense) source of 1,500 steps, with its Q critics."""
    torch.set_num_threads(1)
    return build_kb(
        tmp_path_factory.mktemp("ip"), [TaskSpec("InvertedPendulum-v5", reward="dense")], 1500
    )


@pytest.fixture
def kb_without_critics(tmp_path: Path) -> KnowledgeBase:
    """An InvertedPendulum entry consolidated as before entries kept Q critics."""
    return build_kb(tmp_path, [TaskSpec("InvertedPendulum-v5", reward="dense")], 300, False)
