"""The forgetting benchmark times a run's forgetting phase both ways; the records agree."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch

from bench.forgetting import compare, main, parse_task, trained_entry
from workers.core.knowledge import KnowledgeBase


def test_the_memo_evaluates_each_entry_once_with_the_same_records() -> None:
    torch.set_num_threads(1)
    tasks = [parse_task("InvertedPendulum-v5:dense"), parse_task("InvertedDoublePendulum-v5")]
    report = compare(tasks, steps=60, episodes=1)
    assert report["tasks"] == ["InvertedPendulum-v5:dense", "InvertedDoublePendulum-v5"]
    assert report["evaluations"] == {"every_entry": 3, "memo": 2, "memo_reused": 1}
    assert report["all_records_equal"] is True
    assert [row["entries"] for row in report["steps"]] == [1, 2]
    assert report["seconds"]["every_entry"] > 0


def test_a_run_s_knowledge_base_is_measured_in_its_order(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    kb = KnowledgeBase(tmp_path)
    for text in ("InvertedDoublePendulum-v5", "InvertedPendulum-v5"):
        trained_entry(kb, parse_task(text), steps=40)
    argv = ["bench.forgetting", "--knowledge-base", str(tmp_path), "--episodes", "1"]
    monkeypatch.setattr(sys, "argv", argv)
    main()
    report = json.loads(capsys.readouterr().out)
    assert report["tasks"] == ["InvertedDoublePendulum-v5", "InvertedPendulum-v5"]
    assert report["evaluations"]["memo"] == 2 and report["all_records_equal"] is True
