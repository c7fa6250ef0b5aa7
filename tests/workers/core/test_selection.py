"""Table 6.1's protocol: every target presented in random orders, choices counted."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.models import ModelConfig
from workers.core.sac import SACConfig, SACTrainer
from workers.core.selection import selection_counts, selection_only, source_selection

ROOT = Path(__file__).resolve().parents[3]
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def kb(tmp_path_factory: pytest.TempPathFactory) -> KnowledgeBase:
    torch.set_num_threads(1)
    base = KnowledgeBase(tmp_path_factory.mktemp("kb"))
    for env_id, reward in (
        ("InvertedPendulum-v5", "dense"),
        ("InvertedDoublePendulum-v5", "default"),
    ):
        trainer = SACTrainer(TaskSpec(env_id, reward=reward), [1], SACConfig(eval_every=300))
        trainer.train(300)
        base.add(
            trainer.dataset(0),
            trainer.policy(0),
            trainer.task,
            trainer.env_info,
            None,
            ModelConfig(epochs=1),
        )
        trainer.close()
    return base


def test_the_cut_budget_stops_after_selection() -> None:
    cut = selection_only("smoke", "InvertedPendulumEnv")
    assert (cut.transfer_steps, cut.fbo_updates, cut.total_steps) == (0, 0, cut.sampling_steps)


def test_every_target_is_presented_instances_times_per_permutation(kb: KnowledgeBase) -> None:
    entries = kb.entries()
    choices = source_selection(entries, permutations=2, budget="smoke", instances=2)
    assert len(choices) == 2 * 2 * len(entries)
    counts = selection_counts(choices)
    assert set(counts) == {e.id for e in entries}
    assert all(sum(row.values()) == 4 for row in counts.values())
    assert all(c.chosen in c.scores for c in choices) and all(len(c.scores) == 2 for c in choices)
    orders = [[c.target for c in choices if c.permutation == p] for p in (0, 1)]
    assert sorted(orders[0]) == sorted(orders[1])  # the same targets, each permutation
    again = source_selection(entries, permutations=2, budget="smoke", instances=2)
    assert [(c.target, c.chosen) for c in again] == [(c.target, c.chosen) for c in choices]


def test_the_command_writes_the_table(kb: KnowledgeBase, tmp_path: Path) -> None:
    out = tmp_path / "selection"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "workers.cli.main",
            "experiment",
            "source-selection",
            "--kb",
            str(kb.directory),
            "--permutations",
            "1",
            "--instances",
            "1",
            "--budget",
            "smoke",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert sum(sum(row.values()) for row in summary["counts"].values()) == 2
    table = (out / "table.md").read_text().splitlines()
    assert len(table) == 2 + 2 and table[0].startswith("| target \\ chosen |")
