"""``StderrProgress``: phase lines, throttled counters that always print their end."""

import io

import pytest

from workers.cli import progress as progress_module
from workers.cli.progress import StderrProgress


def test_a_phase_prints_its_start_and_its_wall_time() -> None:
    stream = io.StringIO()
    with StderrProgress(stream).phase("indexing"):
        pass
    start, end = stream.getvalue().splitlines()
    assert start == "progress: indexing ..."
    assert end.startswith("progress: indexing: done in ") and end.endswith(" s")


def test_a_phase_that_fails_prints_no_done_line() -> None:
    stream = io.StringIO()
    with pytest.raises(RuntimeError), StderrProgress(stream).phase("indexing"):
        raise RuntimeError("boom")
    assert stream.getvalue().splitlines() == ["progress: indexing ..."]


def test_counters_are_throttled_but_print_the_first_and_the_last(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    clock = iter([0.0, 0.0, 1.0, 2.0, 6.0, 7.0, 7.5])
    monkeypatch.setattr(progress_module.time, "monotonic", lambda: next(clock))
    stream = io.StringIO()
    report = StderrProgress(stream, every=5.0).counter("rows", "rows")
    for done in (100, 200, 300, 400, 450, 1000):
        report(done, 1000)
    lines = stream.getvalue().splitlines()
    assert [line.split(": ")[2].split()[0] for line in lines] == [
        "100/1,000",
        "400/1,000",
        "1,000/1,000",
    ]
    assert lines[-1].startswith("progress: rows: 1,000/1,000 rows (100 %)")


def test_index_rows_get_one_counter_per_space() -> None:
    stream = io.StringIO()
    report = StderrProgress(stream).rows("source")
    report("states", 5, 10)
    report("actions", 10, 10)
    report("states", 10, 10)
    assert [line.split(":")[1] for line in stream.getvalue().splitlines()] == [
        " indexing the source states",
        " indexing the source actions",
        " indexing the source states",
    ]
