"""The checkpoint files on their own: what they say to build, and what they refuse."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from workers.core.envs import TaskSpec
from workers.core.sac import SACConfig, SACTrainer
from workers.core.sac.checkpoint import read_checkpoint


@pytest.fixture
def saved(pendulum: TaskSpec, small_config: SACConfig, tmp_path: Path) -> Path:
    """A checkpoint of a two-seed trainer after 60 steps."""
    trainer = SACTrainer(pendulum, [3, 7], small_config)
    trainer.train(60)
    trainer.save_checkpoint(tmp_path / "ckpt")
    trainer.close()
    return tmp_path / "ckpt"


def _edit_state(directory: Path, **changes: object) -> None:
    path = directory / "state.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), **changes}))


def test_a_checkpoint_says_which_trainer_to_build(
    saved: Path, pendulum: TaskSpec, small_config: SACConfig
) -> None:
    checkpoint = read_checkpoint(saved)
    assert (checkpoint.task, checkpoint.seeds, checkpoint.config) == (
        pendulum,
        [3, 7],
        small_config,
    )
    assert sorted(p.name for p in saved.iterdir()) == ["state.json", "tensors.pt"]


def test_a_folder_without_both_files_is_no_checkpoint(saved: Path) -> None:
    (saved / "tensors.pt").unlink()
    with pytest.raises(FileNotFoundError, match="holds no checkpoint"):
        read_checkpoint(saved)


def test_an_unknown_format_is_refused(saved: Path) -> None:
    _edit_state(saved, format=2)
    with pytest.raises(ValueError, match="unknown checkpoint format 2"):
        SACTrainer.load_checkpoint(saved)


def test_files_from_different_steps_are_refused(saved: Path) -> None:
    _edit_state(saved, num_steps=61)
    with pytest.raises(ValueError, match="different steps"):
        read_checkpoint(saved)
