"""Table 5.1's resumable cells are reused only when they ran as this run would run them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from bench.table51 import cached_cell
from bench.table51_report import markdown

SOURCES = ["Hopper-v5/default n=200000 return=310.355"]
OTHER = ["Hopper-v5/default n=200000 return=1661.000"]
BUDGET: dict[str, Any] = {"total_steps": 60000, "hidden_sizes": [256, 256]}
SEEDS = [0, 1, 2, 3, 4]


def _cell(tmp_path: Path, **fields: Any) -> Path:
    path = tmp_path / "cell.json"
    cell = {"kb": OTHER, "budget": BUDGET, "seeds": SEEDS, "curves": [[1.0]], **fields}
    path.write_text(json.dumps(cell))
    return path


def test_a_cell_of_other_sources_is_run_again_unless_it_reads_none(tmp_path: Path) -> None:
    path = _cell(tmp_path)
    assert cached_cell(path, "simknot", SOURCES, BUDGET, SEEDS) is None
    assert cached_cell(path, "apgt", SOURCES, BUDGET, SEEDS) is None
    assert cached_cell(path, "sac", SOURCES, BUDGET, SEEDS) == json.loads(path.read_text())
    assert cached_cell(path, "sac-fbo", SOURCES, BUDGET, SEEDS) is not None
    assert cached_cell(path, "simknot", OTHER, BUDGET, SEEDS) is not None


def test_a_cell_of_another_budget_or_other_seeds_is_run_again(tmp_path: Path) -> None:
    path = _cell(tmp_path)
    assert cached_cell(path, "sac", OTHER, {**BUDGET, "total_steps": 20000}, SEEDS) is None
    assert cached_cell(path, "sac", OTHER, BUDGET, [0, 1, 2]) is None
    assert cached_cell(path, "simknot", OTHER, BUDGET, [0, 1, 2]) is None


def test_a_missing_cell_is_run(tmp_path: Path) -> None:
    assert cached_cell(tmp_path / "absent.json", "sac", SOURCES, BUDGET, SEEDS) is None


def test_the_markdown_table_shows_each_methods_best_period_and_the_seeds() -> None:
    period = {"method": "simknot", "start_step": 5000.0, "end_step": 9000.0, "points": 5}
    summary = {
        "mean": {"sac": [0.0], "simknot": [1.0]},
        "significant_periods": [
            {**period, "mean_return": 812.25},
            {**period, "start_step": 15000.0, "end_step": 16000.0, "mean_return": 700.0},
        ],
    }
    alone = {"mean": {"sac": [0.0]}, "significant_periods": []}
    table = markdown({"targets": {"ip-dense": summary, "hopper": alone}})
    ours, seeds = table.split("The seed's")
    assert "| method | Hopper | IP |" in ours  # the seed's column order
    assert "| SimKnoT MSS | not run | **812.2 / 5, 9** (+1 more) |" in ours
    assert "| SAC | no other method run | — |" in ours
    assert "| APGT | not run | not run |" in ours
    assert "| SimKnoT MSS | **2014.9 / 944, 945** | **9998.6 / 302, 303** |" in seeds
    assert "| SAC+FBO | 182.9 / 45, 46 | 373.6 / 16, 21 |" in seeds
