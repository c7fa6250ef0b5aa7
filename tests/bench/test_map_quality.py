import json
from pathlib import Path

import numpy as np
import pytest

from bench.map_quality import main
from workers.core.knowledge import KnowledgeBase

TWIN = "workers.core.envs.twins:InvertedPendulum-shuffled-v0"


def test_every_map_is_measured_beside_the_true_one_and_a_seed_is_not_run_twice(
    kb_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    entry = KnowledgeBase(kb_path).entries()[0].id
    out = tmp_path / "out"
    argv = ["--kb", str(kb_path), "--entry", entry, "--targets", TWIN, "--seeds", "0",
            "--budget", "smoke", "--episodes", "1", "--out", str(out)]  # fmt: skip
    summary = main(argv)
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1]) == summary
    record = json.loads((out / "InvertedPendulum-shuffled-v0" / "seed-0.json").read_text())
    assert set(record["maps"]) == {"reba", "dynamics", "identity", "constant", "random", "true"}
    true = record["maps"]["true"]
    assert true["state_error"] == 0.0 and true["action_error"] == 0.0
    assert true["dynamics_error"]["ratio"] > 0  # a smoke model (1 epoch) ranks nothing yet
    assert record["maps"]["constant"]["dynamics_error"]["collapsed"]
    for row in record["maps"].values():
        assert len(row["returns"]) == 1
        assert set(row["skill"]) == {"ratio", "mapped", "random", "source"}
    assert record["dynamics"]["start"] in record["dynamics"]["starts"]
    maps = summary["targets"][TWIN]["maps"]
    assert maps["true"]["state_error"]["mean"] == 0.0
    assert np.isfinite(maps["dynamics"]["dynamics_ratio"]["mean"])
    before = (out / "InvertedPendulum-shuffled-v0" / "seed-0.json").stat().st_mtime_ns
    again = main([*argv, "--no-reba", "--markdown"])  # the finished seed is read back
    assert again["targets"] == summary["targets"]
    printed = capsys.readouterr().out.strip().splitlines()
    assert printed[0].startswith("| target | seeds | dynamics |")
    row = printed[2].split(" | ")
    assert row[0] == "| InvertedPendulum-shuffled-v0" and row[1] == "1"
    assert row[5] == "—"  # no hand-written map between a task and its own twin
    assert row[9] == f"{maps['true']['skill_ratio']['mean']:.2f} ± 0.00"  # one seed: no spread
    assert row[2] == f"**{maps['dynamics']['skill_ratio']['mean']:.2f} ± 0.00**"
    assert (out / "InvertedPendulum-shuffled-v0" / "seed-0.json").stat().st_mtime_ns == before


def test_between_two_bodies_the_hand_written_map_is_measured_and_can_head_the_table(
    kb_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    entry = KnowledgeBase(kb_path).entries()[0].id  # InvertedPendulum
    argv = ["--kb", str(kb_path), "--entry", entry, "--targets", "InvertedDoublePendulum-v5",
            "--seeds", "0", "--budget", "smoke", "--episodes", "1", "--out", str(tmp_path),
            "--no-reba", "--markdown", "--headline", "hand_written"]  # fmt: skip
    summary = main(argv)
    record = json.loads((tmp_path / "InvertedDoublePendulum-v5" / "seed-0.json").read_text())
    assert set(record["maps"]) == {"dynamics", "hand_written", "constant", "random"}
    assert record["maps"]["hand_written"]["dynamics_error"]["ratio"] > 0
    printed = capsys.readouterr().out.strip().splitlines()
    assert printed[0].startswith("| target | seeds | hand-written | ≥ 0.8 | p (> 0) | dynamics |")
    skill = summary["targets"]["InvertedDoublePendulum-v5"]["maps"]["hand_written"]["skill_ratio"]
    assert printed[2].split(" | ")[2] == f"**{skill['mean']:.2f} ± 0.00**"
