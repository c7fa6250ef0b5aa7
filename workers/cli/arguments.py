"""Argument types shared by the subcommands (each error is one line, exit status 2)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from workers.cli.errors import CliError


def seed_list(text: str) -> list[int]:
    """``"0,1,2"`` → ``[0, 1, 2]`` (distinct ints)."""
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of ints: {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds):
        raise argparse.ArgumentTypeError(f"need distinct seeds, got {text!r}")
    return seeds


def positive(text: str) -> int:
    """An int ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def json_object(text: str) -> dict[str, Any]:
    """A JSON object."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not JSON: {exc}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("must be a JSON object")
    return value


def new_run_folder(out: Path) -> Path:
    """Create ``out``, refusing to touch an existing non-empty folder."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CliError(f"--out: {out} exists and is not empty")
    out.mkdir(parents=True, exist_ok=True)
    return out


def existing_file(text: str) -> Path:
    """A path that exists."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"no such file: {text}")
    return path


def existing_dir(text: str) -> Path:
    """A folder that exists."""
    path = Path(text)
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"no such folder: {text}")
    return path


def transfer_mode_name(text: str) -> str:
    """A transfer mode (``seed``, ``warm-start``, ``roll-in``)."""
    from workers.core.transfer.mode_names import check_transfer_mode

    try:
        return check_transfer_mode(text, "--transfer-mode")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_transfer_mode_argument(parser: argparse.ArgumentParser) -> None:
    """``--transfer-mode``: folded into the budget (``budget.transfer_mode``)."""
    parser.add_argument(
        "--transfer-mode",
        type=transfer_mode_name,
        default=None,
        help="how the chosen source enters the target's learner: seed (Algorithm 2 as "
        "written), warm-start (the default) or roll-in; docs/simknot-core.md",
    )
