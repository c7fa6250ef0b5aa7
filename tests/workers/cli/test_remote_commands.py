"""``simknot submit/status/matrix/cancel`` input handling (the happy path is end to end)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from simknot.sequence_files import SequenceFileError, sequence_body

ROOT = Path(__file__).resolve().parents[3]


def test_a_sequence_file_becomes_the_post_body() -> None:
    body = sequence_body(
        {
            "name": "s",
            "method": "simknot",
            "budget": "smoke",
            "seeds": [0, 1],
            "knowledge_base": 4,
            "tasks": [{"id": 7}, {"name": "ip", "env_id": "InvertedPendulum-v5"}],
        }
    )
    assert body["knowledge_base_id"] == 4 and "knowledge_base" not in body
    assert body["tasks"] == [7, {"name": "ip", "env_id": "InvertedPendulum-v5"}]


@pytest.mark.parametrize(
    ("document", "message"),
    [
        ([1, 2], "mapping"),
        ({"name": "s", "tasks": [], "colour": "red"}, "unknown keys"),
        ({"name": "s", "tasks": []}, "non-empty"),
        ({"name": "s", "knowledge_base": "kb/", "tasks": [{"id": 1}]}, "offline"),
    ],
)
def test_bad_sequence_files_are_refused(document: object, message: str) -> None:
    with pytest.raises(SequenceFileError, match=message):
        sequence_body(document)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["submit", "{file}"], "not valid YAML"),
        (["status", "1"], "no token"),
        (["cancel", "nope"], "invalid int value"),
    ],
)
def test_errors_are_one_line_and_exit_2(tmp_path: Path, argv: list[str], message: str) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    argv = [a.replace("{file}", str(bad)) for a in argv]
    done = subprocess.run(
        [sys.executable, "-m", "workers.cli.main", *argv, "--data-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert message in done.stderr


def test_an_unreachable_service_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "api-token").write_text("skt_x\n")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "workers.cli.main",
            "status",
            "1",
            "--data-dir",
            str(tmp_path),
            "--api-url",
            "http://127.0.0.1:1",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert "cannot reach the service" in done.stderr
