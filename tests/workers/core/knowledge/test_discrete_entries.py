"""Discrete entries (Chapter 4): a stored Q table, kind filtering, forgetting of its policy."""

import json
from pathlib import Path

import numpy as np
import pytest

from workers.core.envs import EnvInfo, TaskSpec, describe_env, make_env
from workers.core.knowledge import KnowledgeBase
from workers.core.knowledge.forgetting import check_forgetting, evaluate_q_table

LAKE = TaskSpec("FrozenLake-v1", {"is_slippery": False})
CAR = TaskSpec("MountainCar-v0", discretize="seed")
LEFT, DOWN, RIGHT, UP = range(4)


def _info(task: TaskSpec) -> EnvInfo:
    env = make_env(task)
    try:
        return describe_env(env)
    finally:
        env.close()


def perfect_lake_table() -> np.ndarray:
    """SFFF / FHFH / FFFH / HFFG: right, right, down, down, down, right."""
    q = np.zeros((16, 4))
    for state, action in ((0, RIGHT), (1, RIGHT), (2, DOWN), (6, DOWN), (10, DOWN), (14, RIGHT)):
        q[state, action] = 1.0
    return q


def test_add_q_table_stores_a_discrete_entry(tmp_path: Path) -> None:
    kb = KnowledgeBase(tmp_path)
    q = np.random.default_rng(0).normal(size=(16, 4))
    entry = kb.add_q_table(q, LAKE, _info(LAKE), 0.75, 1234, seed=3, extra={"name": "lake"})
    assert entry.kind == "discrete"
    assert sorted(p.name for p in entry.directory.iterdir()) == ["entry.json", "q_table.npy"]
    meta = json.loads((entry.directory / "entry.json").read_text())
    assert meta["kind"] == "discrete" and meta["id"] == entry.id and meta["ordinal"] == 0
    assert (meta["n_states"], meta["n_actions"]) == (16, 4)
    assert (meta["n_transitions"], meta["final_return"], meta["seed"]) == (1234, 0.75, 3)
    assert meta["name"] == "lake" and meta["task"] == LAKE.to_dict()
    assert meta["env"]["observation_space"]["n"] == 16
    stored = entry.q_table()
    np.testing.assert_array_equal(stored, q)
    assert stored.dtype == np.float64 and stored.shape == (16, 4)
    assert kb.entry(entry.id).q_table().tolist() == q.tolist()


def test_a_discretised_task_keeps_its_grid_and_an_integer_table_becomes_float(
    tmp_path: Path,
) -> None:
    entry = KnowledgeBase(tmp_path).add_q_table(
        np.zeros((400, 3), np.int64), CAR, _info(CAR), None, 0
    )
    assert entry.meta["task"]["discretize"] == "seed" and entry.meta["final_return"] is None
    assert TaskSpec.from_dict(entry.meta["task"]) == CAR
    assert entry.q_table().dtype == np.float64


def test_entries_filter_by_kind(tmp_path: Path) -> None:
    kb = KnowledgeBase(tmp_path)
    # An entry written before kinds existed has no "kind": it is a continuous one.
    legacy = tmp_path / "entries" / "000-legacy"
    legacy.mkdir(parents=True)
    (legacy / "entry.json").write_text(json.dumps({"id": "000-legacy", "ordinal": 0}))
    first = kb.add_q_table(np.zeros((16, 4)), LAKE, _info(LAKE), None, 0)
    second = kb.add_q_table(np.ones((400, 3)), CAR, _info(CAR), None, 0)
    assert [e.id for e in kb.entries()] == ["000-legacy", first.id, second.id]
    assert first.id.startswith("001-") and second.id.startswith("002-")
    assert [e.id for e in kb.entries("discrete")] == [first.id, second.id]
    assert [e.id for e in kb.entries("continuous")] == ["000-legacy"]
    assert kb.entries("continuous")[0].kind == "continuous"


@pytest.mark.parametrize(
    "bad",
    [
        np.array([[0.0, np.nan], [1.0, 2.0]]),
        np.array([[0.0, np.inf]]),
        np.zeros(16),
        np.zeros((2, 16, 4)),
    ],
)
def test_a_table_that_is_not_a_finite_matrix_is_rejected(tmp_path: Path, bad: np.ndarray) -> None:
    kb = KnowledgeBase(tmp_path)
    with pytest.raises(ValueError, match="finite"):
        kb.add_q_table(bad, LAKE, _info(LAKE), None, 0)
    assert kb.entries() == []


def test_a_perfect_table_is_evaluated_greedily(tmp_path: Path) -> None:
    assert evaluate_q_table(perfect_lake_table(), LAKE, episodes=3, seed=0) == 1.0
    kb = KnowledgeBase(tmp_path)
    entry = kb.add_q_table(perfect_lake_table(), LAKE, _info(LAKE), 1.0, 600)
    car = kb.add_q_table(np.zeros((400, 3)), CAR, _info(CAR), -200.0, 0)
    records = check_forgetting(kb.entries(), episodes=3, seed=0)
    assert [r.entry_id for r in records] == [entry.id, car.id]
    lake_record, car_record = records
    assert lake_record.current_return == 1.0 and lake_record.stored_return == 1.0
    assert lake_record.change == 0.0
    # An all-zero MountainCar table walks at random and never reaches the flag in 200 steps
    assert car_record.current_return == -200.0 and car_record.change == 0.0


def test_a_useless_table_has_forgotten(tmp_path: Path) -> None:
    kb = KnowledgeBase(tmp_path)
    wrong = np.zeros((16, 4))
    wrong[:, UP] = 1.0  # bumps into the top wall until the time limit
    kb.add_q_table(wrong, LAKE, _info(LAKE), 1.0, 0)
    [record] = check_forgetting(kb.entries(), episodes=2, seed=0)
    assert record.current_return == 0.0 and record.change == -1.0


def test_a_corrupted_q_table_fails_loudly(tmp_path: Path) -> None:
    kb = KnowledgeBase(tmp_path)
    entry = kb.add_q_table(perfect_lake_table(), LAKE, _info(LAKE), 1.0, 0)
    (entry.directory / "q_table.npy").write_bytes(b"not a numpy file")
    with pytest.raises(RuntimeError, match=f"entry {entry.id} cannot be loaded"):
        check_forgetting([entry], episodes=1)
    (entry.directory / "q_table.npy").unlink()
    with pytest.raises(RuntimeError, match=f"entry {entry.id} cannot be loaded"):
        check_forgetting([entry], episodes=1)
