"""``simknot api``/``migrate`` refuse tokens that are no secrets and keep files private (#13)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

SIMKNOT = [sys.executable, "-m", "workers.cli.main"]
ROOT = Path(__file__).resolve().parents[3]


def _run(argv: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    clean = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
    return subprocess.run(
        [*SIMKNOT, *argv],
        cwd=ROOT,
        env={**clean, **(env or {})},
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("content", "env", "message"),
    [
        ("", {}, "api-token is empty"),
        ("x\n", {}, "only 1 characters"),
        (None, {"SIMKNOT_WORKER_TOKEN": "  "}, "SIMKNOT_WORKER_TOKEN is empty"),
    ],
)
def test_api_refuses_a_token_that_is_no_secret_in_one_line(
    tmp_path: Path, content: str | None, env: dict[str, str], message: str
) -> None:
    if content is not None:
        (tmp_path / "api-token").write_text(content)
    done = _run(["api", "--data-dir", str(tmp_path), "--port", "1"], env)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert message in done.stderr
    assert "16" in done.stderr


def test_migrate_creates_a_private_database(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    done = _run(["migrate", "--data-dir", str(data_dir)])
    assert done.returncode == 0, done.stderr
    assert stat.S_IMODE(data_dir.stat().st_mode) == 0o700
    assert stat.S_IMODE((data_dir / "simknot.sqlite").stat().st_mode) == 0o600
