"""Table 5.1's resumable cells are reused only against the sources they ran with."""

from __future__ import annotations

import json
from pathlib import Path

from bench.table51 import cached_cell

SOURCES = ["Hopper-v5/default n=200000 return=310.355"]
OTHER = ["Hopper-v5/default n=200000 return=1661.000"]


def test_a_cell_of_other_sources_is_run_again_unless_it_reads_none(tmp_path: Path) -> None:
    path = tmp_path / "simknot.json"
    path.write_text(json.dumps({"kb": OTHER, "curves": [[1.0]]}))
    assert cached_cell(path, "simknot", SOURCES) is None
    assert cached_cell(path, "apgt", SOURCES) is None
    assert cached_cell(path, "sac", SOURCES) == {"kb": OTHER, "curves": [[1.0]]}
    assert cached_cell(path, "sac-fbo", SOURCES) is not None
    assert cached_cell(path, "simknot", OTHER) == {"kb": OTHER, "curves": [[1.0]]}


def test_a_missing_cell_is_run(tmp_path: Path) -> None:
    assert cached_cell(tmp_path / "absent.json", "sac", SOURCES) is None
