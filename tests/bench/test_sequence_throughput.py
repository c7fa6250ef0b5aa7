"""Sequence throughput is read from run folders, a run continued in segments included."""

from __future__ import annotations

import json
import os
from datetime import datetime, timedelta
from pathlib import Path

from bench.sequence_throughput import compare

START = datetime(2026, 12, 24, 1, 0, 0)


def _run(folder: Path, kb: Path, started: datetime, entries: list[tuple[str, float]]) -> Path:
    """A run folder whose knowledge base gained ``entries`` (name, seconds after its start)."""
    folder.mkdir(parents=True)
    record = {"created_at": started.isoformat(), "kb": str(kb)}
    (folder / "run.json").write_text(json.dumps(record))
    for name, seconds in entries:
        entry = kb / "entries" / f"{len(list((kb / 'entries').glob('*'))):03d}-{name}"
        entry.mkdir(parents=True)
        meta = {"name": name, "created_at": (started + timedelta(seconds=seconds)).isoformat(),
                "final_return": 1.0, "transferred_from": None, "alignment": None}  # fmt: skip
        (entry / "entry.json").write_text(json.dumps(meta))
    return folder


def test_a_sequence_in_two_segments_is_timed_as_one_run(tmp_path: Path) -> None:
    kb = tmp_path / "kb-before"
    (kb / "entries").mkdir(parents=True)
    first = _run(tmp_path / "b1", kb, START, [("a", 100.0), ("b", 300.0)])
    later = START + timedelta(hours=2)  # the entries of the first segment predate this run
    second = _run(tmp_path / "b2", kb, later, [("c", 200.0)])
    after_kb = tmp_path / "kb-after"
    (after_kb / "entries").mkdir(parents=True)
    whole = _run(tmp_path / "a", after_kb, START, [("a", 60.0), ("b", 150.0), ("c", 250.0)])

    report = compare([first, second], [whole], None)

    assert [s["task"] for s in report["steps"]] == ["a", "b", "c"]
    assert [s["before_s"] for s in report["steps"]] == [100.0, 300.0, 500.0]
    assert [s["step_before_s"] for s in report["steps"]] == [100.0, 200.0, 200.0]
    assert [s["step_after_s"] for s in report["steps"]] == [60.0, 90.0, 100.0]
    assert report["wall_before_s"] == 500.0 and report["ratio"] == 0.5
    assert report["all_same"] is True
    assert "curves_same" not in report  # no summary.json: curves are not compared


def test_an_earlier_report_is_the_before_side_and_the_cpu_log_splits_by_step(
    tmp_path: Path,
) -> None:
    earlier = {"steps": [{"task": "a", "before_s": 100.0}, {"task": "b", "before_s": 300.0}]}
    (tmp_path / "earlier.json").write_text(json.dumps(earlier))
    after_kb = tmp_path / "kb-after"
    (after_kb / "entries").mkdir(parents=True)
    run = _run(tmp_path / "a", after_kb, START, [("a", 40.0), ("b", 120.0)])
    hz, origin = os.sysconf("SC_CLK_TCK"), START.timestamp()
    # two cores: both busy for the first 40 s, one of them idle for the next 80 s
    samples = [(origin, 0, 0), (origin + 40, 80 * hz, 0), (origin + 120, 160 * hz, 80 * hz)]
    (tmp_path / "cpu.log").write_text("".join(f"{t} {b} {i}\n" for t, b, i in samples))

    report = compare([], [run], None, tmp_path / "earlier.json", tmp_path / "cpu.log")

    assert [s["step_before_s"] for s in report["steps"]] == [100.0, 200.0]
    assert report["ratio"] == 0.4 and report["all_same"] is None
    assert report["steps"][0]["same"] == {
        "task": True, "chosen": None, "final_return": None, "alignment": None
    }  # fmt: skip
    assert report["cpu"]["steps"] == [
        {"busy_core_s": 80.0, "idle_core_s": 0.0}, {"busy_core_s": 80.0, "idle_core_s": 80.0}
    ]  # fmt: skip
    assert report["cpu"]["idle_core_s"] == 80.0


def _set_alignment(run: Path, step: int, alignment: dict[str, object]) -> None:
    kb = Path(json.loads((run / "run.json").read_text())["kb"])
    path = sorted((kb / "entries").iterdir())[step] / "entry.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "alignment": alignment}))


def test_a_reference_only_the_after_code_computes_is_listed_not_a_difference(
    tmp_path: Path,
) -> None:
    before = _run(tmp_path / "b", tmp_path / "kb-b", START, [("a", 100.0), ("b", 200.0)])
    after = _run(tmp_path / "a", tmp_path / "kb-a", START, [("a", 50.0), ("b", 100.0)])
    stored = {"margin": 0.1, "score_std": 0.02, "reference_scores": {"collapse": 0.9}}
    _set_alignment(before, 1, stored)
    grown = {**stored, "reference_scores": {"collapse": 0.9, "identity_env": 0.05}}
    _set_alignment(after, 1, grown)

    report = compare([before], [after], None)
    assert report["all_same"] is True
    assert [s["added_references"] for s in report["steps"]] == [[], ["identity_env"]]

    _set_alignment(after, 1, {**grown, "reference_scores": {"collapse": 0.8}})  # changed
    changed = compare([before], [after], None)
    assert changed["all_same"] is False and changed["steps"][1]["same"]["alignment"] is False
    _set_alignment(after, 1, {**stored, "margin": 0.2})
    assert compare([before], [after], None)["steps"][1]["same"]["alignment"] is False
