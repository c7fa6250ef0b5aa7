"""What every run records to be reproducible: seeds, config, package versions, git revision."""

from __future__ import annotations

import json
import platform
import subprocess
import sys
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

TRACKED_PACKAGES = ("simknot", "torch", "numpy", "gymnasium", "mujoco")


def package_versions(names: tuple[str, ...] = TRACKED_PACKAGES) -> dict[str, str | None]:
    """Installed versions of ``names`` (``None`` where a package is absent)."""
    versions: dict[str, str | None] = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def git_revision(directory: Path | None = None) -> dict[str, Any]:
    """The source tree's commit and whether it had uncommitted changes, if it is a checkout."""
    directory = directory or Path(__file__).resolve().parent

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(
                ["git", *args],
                cwd=directory,
                capture_output=True,
                text=True,
                timeout=5,
                check=False,
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    dirty = None if commit is None else bool(git("status", "--porcelain", "--untracked-files=no"))
    return {"commit": commit, "dirty": dirty}


def cuda_devices() -> list[str]:
    """The CUDA devices this process can use, by name (empty on a CPU-only machine)."""
    import torch  # here, not at import: the record of a run is written once

    if not torch.cuda.is_available():
        return []
    return [torch.cuda.get_device_name(i) for i in range(torch.cuda.device_count())]


def cpu_description(cpuinfo: Path = Path("/proc/cpuinfo")) -> dict[str, str | None]:
    """The processor, and the instruction set torch's CPU kernels were dispatched to.

    Floating-point results of the same code and seeds can differ between, say, AVX2 and AVX-512
    kernels, and a 200k-step SAC run amplifies the difference: the record says which ran.
    """
    import torch  # here, not at import (see cuda_devices)

    model = None
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "model": model or platform.processor() or None,
        "kernels": torch.backends.cpu.get_cpu_capability(),
    }


def run_metadata(**fields: Any) -> dict[str, Any]:
    """The record of a run: the caller's fields plus environment facts and a timestamp."""
    return {
        **fields,
        "created_at": datetime.now(UTC).isoformat(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu_description(),
        "cuda_devices": cuda_devices(),
        "packages": package_versions(),
        "git": git_revision(),
        "command": sys.argv,
    }


def write_run_record(directory: Path, **fields: Any) -> dict[str, Any]:
    """Write ``run.json`` (:func:`run_metadata` of ``fields``) into ``directory``."""
    record = run_metadata(**fields)
    (directory / "run.json").write_text(json.dumps(record, indent=2))
    return record
