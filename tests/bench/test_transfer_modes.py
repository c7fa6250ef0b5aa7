import json
from pathlib import Path

import pytest

from bench.transfer_modes import compare, main
from workers.core.metrics import total_reward


def test_every_mode_is_compared_with_scratch_and_a_run_is_not_run_twice(
    kb_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["--kb", str(kb_path), "--target", "InvertedPendulum-v5", "--reward", "dense",
            "--modes", "seed,warm-start", "--seeds", "0,1", "--budget", "smoke",
            "--out", str(tmp_path / "out")]  # fmt: skip
    summary = main(argv)
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1]) == summary
    assert sorted(summary["modes"]) == ["seed", "warm-start"]
    scratch = json.loads((tmp_path / "out" / "scratch.json").read_text())
    for mode, numbers in summary["modes"].items():
        record = json.loads((tmp_path / "out" / f"{mode}.json").read_text())
        assert len(numbers["eq61"]) == 2 and numbers["seconds"] > 0
        area = total_reward(record["steps"], record["curves"][0])
        base = total_reward(scratch["steps"], scratch["curves"][0])
        assert numbers["eq61"][0] == pytest.approx((area - base) / abs(base))
        assert numbers["scratch_final_returns"] == [c[-1] for c in scratch["curves"]]
        assert set(numbers["references"]) >= {"random", "constant"} or not record["chosen"][0]
    assert summary["modes"]["seed"]["judge_kept"] is None  # Algorithm 1 as written
    assert len(summary["modes"]["warm-start"]["judge_kept"]) == 2
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "out").glob("*.json")}
    main(argv)  # resumes: every run is already there
    after = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "out").glob("*.json")}
    assert {k: v for k, v in after.items() if k != "summary.json"} == {
        k: v for k, v in before.items() if k != "summary.json"
    }


def test_the_return_after_the_set_up_is_the_first_evaluation_past_the_period_start() -> None:
    phases = [{"name": "sampling", "start_step": 0, "end_step": 10},
              {"name": "transfer", "start_step": 10, "end_step": 20}]  # fmt: skip
    record = {"steps": [0, 10, 20], "curves": [[0.0, 1.0, 5.0]], "phases": phases,
              "chosen": ["e"], "judge": None, "warm_start": [None], "skill_check": None,
              "seconds": 1.0}  # fmt: skip
    scratch = {**record, "curves": [[0.0, 1.0, 2.0]]}
    numbers = compare(record, scratch, {"e": 7.0})
    assert numbers["start_returns"] == [5.0]  # step 10 is evaluated before the set-up
    assert numbers["source_returns"] == [7.0]
    assert numbers["eq61"][0] == pytest.approx((35.0 - 20.0) / 20.0)
    assert numbers["welch_p"] is None  # one seed: no test
