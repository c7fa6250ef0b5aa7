"""``simknot lifelong``: a sequence offline, with its report, summary and figures."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

pytestmark = pytest.mark.slow


def test_a_smoke_sequence_offline_writes_report_summary_and_figures(tmp_path: Path) -> None:
    sequence = tmp_path / "two.yaml"
    sequence.write_text(
        "name: two\nmethod: simknot\nbudget: smoke\nseeds: [0, 1]\ntasks:\n"
        "  - {name: ip-dense, env_id: InvertedPendulum-v5, reward: dense, threshold: 100}\n"
        "  - {name: idp, env_id: InvertedDoublePendulum-v5}\n"
    )
    out = tmp_path / "run"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "workers.cli.main",
            "lifelong",
            "--sequence",
            str(sequence),
            "--out",
            str(out),
            "--transfer-mode",
            "seed",  # Algorithm 1 as written: step 1 transfers, unjudged
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    last = json.loads(done.stdout.strip().splitlines()[-1])
    assert [s["task"] for s in last["steps"]] == ["ip-dense", "idp"]
    summary = json.loads((out / "summary.json").read_text())
    first, second = summary["steps"]
    assert first["chosen_entry"] is None and first["similarity"] == {}
    assert second["chosen_entry"] == first["entry_id"]
    assert second["metrics"]["transfer_mode"] == "seed" and second["metrics"]["judge"] is None
    assert set(second["similarity"]) == {first["entry_id"]}
    for step in summary["steps"]:
        metrics = step["metrics"]
        assert all(math.isfinite(metrics[k]) for k in ("total_reward", "scratch_total_reward"))
        assert isinstance(metrics["significant_periods"], list)
        assert len(step["forgetting"]) == step["position"] + 1
    assert math.isfinite(summary["total_reward_ratio_sum"]) and summary["complete"] is True
    assert (summary["guard_asked"], summary["guard_fired"]) == (0, 0)  # not asked for
    names = sorted(p.name for p in (out / "figures").iterdir())
    assert names == ["curves-0.png", "curves-1.png", "ratios.png", "similarity.png"]
    assert all((out / "figures" / n).read_bytes()[:4] == b"\x89PNG" for n in names)
    report = (out / "report.md").read_text()
    assert "| 1 | idp | 0: ip-dense |" in report and "figures/similarity.png" in report
    assert "Transfer mode `seed` (unjudged)." in report
    # Step 1 transferred: its policy's transfer-period episodes against a random policy's.
    assert first["metrics"]["skill_check"] is None
    check = second["metrics"]["skill_check"]
    assert check is not None and len(check["returns"]) == 2  # seeds 0 and 1
    assert "Transferred policy in the transfer period: mean episode return" in report
    if check["warning"] is not None:
        assert f"warning: task 1 (idp): {check['warning']}" in done.stderr
        assert "(**no skill carried**)" in report
    assert (out / "kb" / "entries").is_dir() and json.loads((out / "run.json").read_text())["git"]


def test_a_run_killed_part_way_keeps_the_steps_it_finished(tmp_path: Path) -> None:
    sequence = tmp_path / "three.yaml"
    sequence.write_text(
        "name: three\nbudget: smoke\nseeds: [0]\nbaseline: false\ntasks:\n"
        "  - {name: ip-dense, env_id: InvertedPendulum-v5, reward: dense}\n"
        "  - {name: idp, env_id: InvertedDoublePendulum-v5}\n"
        "  - {name: ip-again, env_id: InvertedPendulum-v5, reward: dense}\n"
    )
    out = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, "-m", "workers.cli.main", "lifelong", "--sequence", str(sequence),
         "--out", str(out)],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 300
        while not (out / "summary.json").exists() and process.poll() is None:
            assert time.monotonic() < deadline, "no step finished in time"
            time.sleep(0.2)
    finally:
        process.kill()
        process.wait()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["name"] == "three"
    assert [s["task"]["name"] for s in summary["steps"]] == ["ip-dense"]
    assert summary["steps"][0]["curve"] and not (out / "report.md").exists()


def test_a_bad_sequence_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\ntasks: []\n")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "workers.cli.main",
            "lifelong",
            "--sequence",
            str(bad),
            "--out",
            str(tmp_path / "out"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def _lifelong(sequence: Path, out: Path, *options: str) -> dict:
    done = subprocess.run(
        [sys.executable, "-m", "workers.cli.main", "lifelong", "--sequence", str(sequence),
         "--out", str(out), *options],
        cwd=ROOT, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary: dict = json.loads((out / "summary.json").read_text())
    return summary


def test_a_second_run_reuses_the_baselines_kept_in_the_baselines_folder(tmp_path: Path) -> None:
    sequence = tmp_path / "two.yaml"
    sequence.write_text(
        "name: two\nbudget: smoke\nseeds: [0]\ntasks:\n"
        "  - {name: ip-dense, env_id: InvertedPendulum-v5, reward: dense}\n"
        "  - {name: idp, env_id: InvertedDoublePendulum-v5}\n"
    )
    folder = tmp_path / "baselines"
    first = _lifelong(sequence, tmp_path / "first", "--baselines", str(folder))
    again = _lifelong(sequence, tmp_path / "again", "--baselines", str(folder))
    none = _lifelong(sequence, tmp_path / "none", "--baselines", "none", "--processes", "1")

    def sources(summary: dict) -> list[str]:
        return [s["metrics"]["baseline"]["source"] for s in summary["steps"]]

    assert sources(first) == ["transfer-run", "trained"]  # smoke: too short to run beside
    assert sources(again) == ["reused", "reused"] and sources(none) == sources(first)
    assert len(list(folder.glob("*.json"))) == 2
    ratios = [[s["metrics"]["total_reward_ratio"] for s in x["steps"]] for x in (first, again)]
    assert ratios[0] == ratios[1]
    assert "Scratch baseline: reused" in (tmp_path / "again" / "report.md").read_text()
    run = json.loads((tmp_path / "again" / "run.json").read_text())
    assert run["reuse_baselines"] is True and run["concurrent_baseline"] is None


def test_a_guard_with_apgt_is_refused_in_one_line(tmp_path: Path, capsys) -> None:
    from workers.cli.main import main

    sequence = tmp_path / "apgt.yaml"
    sequence.write_text(
        "name: x\nmethod: apgt\nguard: true\ntasks:\n  - env_id: InvertedPendulum-v5\n"
    )
    with pytest.raises(SystemExit) as exit_info:
        main(["lifelong", "--sequence", str(sequence), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert exit_info.value.code == 2 and len(err.splitlines()) == 1
    assert "guard" in err and "apgt computes none" in err, err
    assert not (tmp_path / "out").exists()
