"""Forgetting: stored policies re-evaluated on their tasks; unreadable entries fail loudly."""

from pathlib import Path

import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.knowledge.forgetting import ForgettingMemo, check_forgetting, evaluate_policy
from workers.core.models import ModelConfig
from workers.core.sac import SACConfig, SACTrainer
from workers.core.sac.policy import GaussianPolicy


@pytest.fixture(scope="module")
def trained() -> SACTrainer:
    torch.set_num_threads(1)
    trainer = SACTrainer(
        TaskSpec("InvertedPendulum-v5"), [3], SACConfig(eval_every=400, eval_episodes=3)
    )
    trainer.train(400)
    return trainer


def test_a_stored_policy_is_evaluated_again_on_its_own_task(
    tmp_path: Path, trained: SACTrainer
) -> None:
    stored = float(trained.curve.mean_returns()[-1][0])
    entry = KnowledgeBase(tmp_path).add(
        trained.dataset(0),
        trained.policy(0),
        trained.task,
        trained.env_info,
        stored,
        ModelConfig(epochs=1),
    )
    [record] = check_forgetting([entry], episodes=3)
    assert record.entry_id == entry.id and record.stored_return == stored
    # The same deterministic policy on the same task: returns of the same size
    assert record.current_return > 0
    assert record.change == pytest.approx(record.current_return - stored)
    again = evaluate_policy(entry.policy(), trained.task, 3, seed=0)
    assert again == record.current_return  # the episodes' seeds are fixed


def test_an_unreadable_entry_fails_loudly(tmp_path: Path, trained: SACTrainer) -> None:
    entry = KnowledgeBase(tmp_path).add(
        trained.dataset(0),
        trained.policy(0),
        trained.task,
        trained.env_info,
        None,
        ModelConfig(epochs=1),
    )
    (entry.directory / "policy.pt").write_bytes(b"not a state dict")
    with pytest.raises(RuntimeError, match=f"entry {entry.id} cannot be loaded"):
        check_forgetting([entry], episodes=1)


def test_a_memo_reuses_a_frozen_policy_s_return_and_evaluates_a_replaced_one_anew(
    tmp_path: Path, trained: SACTrainer
) -> None:
    kb = KnowledgeBase(tmp_path)
    entry, other = (
        kb.add(
            trained.dataset(0), policy, trained.task, trained.env_info, None, ModelConfig(epochs=1)
        )
        for policy in (trained.policy(0), _untrained_policy(trained))
    )
    memo = ForgettingMemo()
    first = check_forgetting([entry], episodes=2, memo=memo)
    again = check_forgetting([entry], episodes=2, memo=memo)
    assert (memo.evaluated, memo.reused) == (1, 1)
    assert again == first == check_forgetting([entry], episodes=2)  # the same bits, evaluated
    check_forgetting([entry], episodes=3, memo=memo)  # other episodes: another return
    assert (memo.evaluated, memo.reused) == (2, 1)

    for name in ("policy.pt", "policy.json"):  # the entry's policy replaced by another
        (entry.directory / name).write_bytes((other.directory / name).read_bytes())
    [replaced] = check_forgetting([entry], episodes=2, memo=memo)
    assert (memo.evaluated, memo.reused) == (3, 1)
    assert replaced == check_forgetting([entry], episodes=2)[0] != first[0]

    (entry.directory / "policy.pt").write_bytes(b"not a state dict")  # still read every time
    with pytest.raises(RuntimeError, match=f"entry {entry.id} cannot be loaded"):
        check_forgetting([entry], episodes=2, memo=memo)


def _untrained_policy(trained: SACTrainer) -> GaussianPolicy:
    fresh = SACTrainer(trained.task, [4], SACConfig(eval_every=0))
    try:
        return fresh.policy(0)
    finally:
        fresh.close()
