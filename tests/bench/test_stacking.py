"""The stacking benchmark trains each stack and compares seed 0 with the reference stack's."""

from __future__ import annotations

import torch

from bench.stacking import compare_stacks


def test_each_stack_is_timed_and_the_reference_matches_itself() -> None:
    torch.set_num_threads(1)
    report = compare_stacks("InvertedPendulum-v5", [2, 1], steps=40, learning_starts=10,
                            reference=2)  # fmt: skip
    rows = {row["seeds"]: row for row in report["stacks"]}
    assert set(rows) == {1, 2} and report["reference_stack"] == 2
    assert rows[2]["seed0_same_as_reference"] is True
    assert rows[2]["cost_against_reference"] == 1.0
    assert rows[1]["ms_per_env_step"] > 0
    assert abs(2 * rows[2]["ms_per_env_step_per_seed"] - rows[2]["ms_per_env_step"]) < 0.01


def test_grouped_stacks_train_their_first_group_as_the_reference() -> None:
    torch.set_num_threads(1)
    report = compare_stacks("InvertedPendulum-v5", [2, 4], steps=60, learning_starts=10,
                            reference=2, grouped=True)  # fmt: skip
    rows = {(row["seeds"], row["groups"]): row for row in report["stacks"]}
    assert set(rows) == {(2, 1), (4, 1), (4, 2)} and report["grouped"] is True
    assert rows[(4, 2)]["seed0_same_as_reference"] is True
    assert rows[(4, 2)]["ms_per_env_step"] > 0
