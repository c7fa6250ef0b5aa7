"""``simknot submit`` with sequence files JSON cannot carry: one line, exit 2 (issue #13)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from simknot.sequence_files import SequenceFileError, load_sequence_file
from workers.cli.main import main

ROOT = Path(__file__).resolve().parents[3]
TASKS = "tasks: [{id: 1}]\n"


@pytest.fixture(autouse=True)
def _no_token_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("SIMKNOT_API_TOKEN", raising=False)


def _submit(tmp_path: Path, content: bytes, capsys: pytest.CaptureFixture[str]) -> str:
    """Run ``simknot submit`` on a file with ``content``; its stderr (it must exit 2)."""
    path = tmp_path / "sequence.yaml"
    path.write_bytes(content)
    with pytest.raises(SystemExit) as exited:
        main(["submit", str(path), "--data-dir", str(tmp_path), "--api-url", "http://127.0.0.1:1"])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"name: !!binary aGVsbG8=\n" + TASKS.encode(), "!!binary"),
        (b"name: s\ntasks: !!set {a, b}\n", "!!set"),
        (b"name: !!timestamp 2024-05-01\n" + TASKS.encode(), "!!timestamp"),
        (b"name: s\ntasks: !!omap [{a: 1}]\n", "!!omap"),
        (b"name: s\nbudget: .nan\n" + TASKS.encode(), "JSON cannot carry"),
        (b"name: caf\xe9\n" + TASKS.encode(), "not UTF-8"),
        (b"\xff\xfe\x00\x00", "not UTF-8"),
    ],
)
def test_a_file_json_cannot_carry_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes, message: str
) -> None:
    assert message in _submit(tmp_path, content, capsys)


def test_the_error_points_at_the_value(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: s\ntasks:\n  - !!binary aGVsbG8=\n")
    with pytest.raises(SequenceFileError, match="line 3, column 5"):
        load_sequence_file(path)


def test_unquoted_dates_stay_text(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: 2024-05-01\nseeds: [0]\ntasks: [{id: 1}]\nwhen: 2024-05-01 10:00:00\n")
    document = load_sequence_file(path)
    assert document["name"] == "2024-05-01"
    assert document["when"] == "2024-05-01 10:00:00"
    assert document["seeds"] == [0]


def test_a_date_reaches_the_service_as_text(tmp_path: Path) -> None:
    """End to end through the CLI: the date is no traceback but the service's answer."""
    path = tmp_path / "s.yaml"
    path.write_text("name: 2024-05-01\ntasks: [{id: 1}]\n")
    (tmp_path / "api-token").write_text("skt_" + "t" * 28 + "\n")
    argv = ["submit", str(path), "--data-dir", str(tmp_path), "--api-url", "http://127.0.0.1:1"]
    done = subprocess.run(
        [sys.executable, "-m", "workers.cli.main", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "cannot reach the service" in done.stderr


def test_an_empty_token_file_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "api-token").write_text("\n")
    err = _submit(tmp_path, b"name: s\n" + TASKS.encode(), capsys)
    assert "api-token is empty" in err
