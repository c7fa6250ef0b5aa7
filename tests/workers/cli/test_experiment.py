"""``simknot experiment value-tables`` and ``simknot lifelong`` on discrete tasks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
SIMKNOT = [sys.executable, "-m", "workers.cli.main"]


def _simknot(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*SIMKNOT, *argv], cwd=ROOT, capture_output=True, text=True, timeout=300, check=False
    )


@pytest.mark.slow
def test_value_tables_writes_json_and_markdown(tmp_path: Path) -> None:
    out = tmp_path / "tables"
    done = _simknot(
        "experiment", "value-tables", "--episodes", "300", "--tasks", "FL,MC", "--out", str(out)
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(summary["rankings"]) == {"FL", "MC"}
    tables = json.loads((out / "tables.json").read_text())
    assert tables["config"]["episodes"] == 300 and tables["transfer_seeds"] == [2]
    assert set(tables["transfer_ratio"]["FL"]) == {"MC"}
    assert "Table 4.4" in (out / "tables.md").read_text()
    assert json.loads((out / "run.json").read_text())["kind"] == "value-tables"
    assert "value tables" in done.stderr  # the progress bar


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--tasks", "FL,XX"], "unknown tasks XX"),
        (["--tasks", "FL"], "at least two tasks"),
        (["--twin-seeds", "1,1"], "two different seeds"),
        (["--seeds", "a"], "comma-separated integers"),
        (["--episodes", "0"], "must be at least 1"),
    ],
)
def test_bad_value_tables_input_is_one_line_and_exit_2(
    tmp_path: Path, argv: list[str], message: str
) -> None:
    out = tmp_path / "tables"
    done = _simknot("experiment", "value-tables", *argv, "--out", str(out))
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and message in done.stderr
    assert not out.exists()


@pytest.mark.slow
def test_a_discrete_sequence_offline_reports_episodes(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = _simknot(
        "lifelong",
        "--sequence",
        str(ROOT / "examples" / "discrete-smoke.yaml"),
        "--discrete-similarity",
        "action",
        "--out",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["discrete_similarity"] == "action"
    steps = summary["steps"]
    assert [s["kind"] for s in steps] == ["discrete"] * 4
    assert steps[0]["chosen_entry"] is None and steps[1]["chosen_entry"] is not None
    last = steps[3]
    assert set(last["similarity"]) == {s["entry_id"] for s in steps[:3]}
    # the action score chose the source
    chosen = last["chosen_entry"]
    scores = last["metrics"]["value_similarity"]
    assert last["similarity"] == {k: v["action"] for k, v in scores.items()}
    assert chosen in scores
    assert last["curve"]["steps"][:2] == [0, 50]
    report = (out / "report.md").read_text()
    assert "phases (episodes)" in report
    assert (out / "figures" / "curves-3.png").read_bytes()[:4] == b"\x89PNG"
