"""Re-evaluating a stored policy (the forgetting check) stops inside endless episodes."""

from __future__ import annotations

import time

import pytest

from tests.workers.core.stop_requests import stop_after
from workers.core import stopping
from workers.core.envs import TaskSpec
from workers.core.knowledge.forgetting import evaluate_policy
from workers.core.sac import SACConfig, SACTrainer
from workers.core.stopping import StoppedError

ENDLESS = TaskSpec("Pendulum-v1", env_kwargs={"max_episode_steps": 10**12})


def test_a_policy_evaluation_stops_soon_after_the_request() -> None:
    trainer = SACTrainer(ENDLESS, [0], SACConfig(eval_every=0))
    policy = trainer.policy(0)
    trainer.close()
    event, when = stop_after(0.5)
    with pytest.raises(StoppedError):
        evaluate_policy(policy, ENDLESS, 1, 0, should_stop=event.is_set)
    assert time.monotonic() - when[0] < stopping.POLL_SECONDS + 0.5
