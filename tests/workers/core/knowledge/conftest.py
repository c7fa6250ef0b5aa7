import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.sac import SACConfig, SACTrainer


@pytest.fixture(scope="module")
def trained() -> SACTrainer:
    """300 steps of SAC on InvertedPendulum: a small dataset and policy to consolidate."""
    torch.set_num_threads(1)
    trainer = SACTrainer(TaskSpec("InvertedPendulum-v5"), [7], SACConfig(eval_every=300))
    trainer.train(300)
    return trainer
