import json
from pathlib import Path

import numpy as np
import pytest

from workers.core.knowledge import KnowledgeBase
from workers.core.models import ModelConfig
from workers.core.sac import SACTrainer


def test_an_entry_holds_policy_dataset_index_and_models(
    tmp_path: Path, trained: SACTrainer
) -> None:
    kb = KnowledgeBase(tmp_path)
    assert kb.entries() == []
    entry = kb.add(
        trained.dataset(0),
        trained.policy(0),
        trained.task,
        trained.env_info,
        12.5,
        ModelConfig(epochs=2),
    )
    names = sorted(p.name for p in entry.directory.iterdir())
    assert names == sorted(
        [
            "dataset.npz",
            "entry.json",
            "models.json",
            "models.pt",
            "neighbours_actions.npz",
            "neighbours_states.npz",
            "policy.json",
            "policy.pt",
        ]
    )
    meta = json.loads((entry.directory / "entry.json").read_text())
    assert meta["n_transitions"] == 300 and meta["final_return"] == 12.5
    assert meta["task"]["env_id"] == "InvertedPendulum-v5"
    prepared = entry.prepared()
    assert prepared.state_neighbours is not None
    assert prepared.state_neighbours.indices.shape == (300, 2)
    assert prepared.obs.min() >= 0 and prepared.obs.max() <= 1
    models = entry.source_models()
    assert models.predict("transition", prepared.state_action()[:5]).shape == (5, 4)
    np.testing.assert_array_equal(entry.dataset().obs, trained.dataset(0).obs)


def test_entries_keep_their_order_and_ids(tmp_path: Path, trained: SACTrainer) -> None:
    kb = KnowledgeBase(tmp_path)
    ids = [
        kb.add(
            trained.dataset(0),
            trained.policy(0),
            trained.task,
            trained.env_info,
            None,
            ModelConfig(epochs=1),
        ).id
        for _ in range(3)
    ]
    assert [e.id for e in kb.entries()] == ids
    assert ids[0].startswith("000-") and ids[2].startswith("002-")
    assert kb.entry(ids[1]).id == ids[1]
    with pytest.raises(KeyError):
        kb.entry("nope")


def test_a_failed_consolidation_leaves_no_entry(
    tmp_path: Path, trained: SACTrainer, monkeypatch: pytest.MonkeyPatch
) -> None:
    kb = KnowledgeBase(tmp_path)

    def broken_save(self: object, directory: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr("workers.core.sac.policy.GaussianPolicy.save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        kb.add(
            trained.dataset(0),
            trained.policy(0),
            trained.task,
            trained.env_info,
            None,
            ModelConfig(epochs=1),
        )
    assert kb.entries() == []
    assert list((tmp_path / "entries").iterdir()) == []
