"""Networks on disk as ``<name>.pt`` (tensors only, ``weights_only``) + ``<name>.json``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from torch import Tensor


def save_network(
    directory: str | Path, name: str, state: dict[str, Tensor], meta: dict[str, Any]
) -> Path:
    """Write ``state`` to ``<name>.pt`` and ``meta`` (what rebuilds it) to ``<name>.json``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    torch.save(state, directory / f"{name}.pt")
    (directory / f"{name}.json").write_text(json.dumps(meta, indent=2))
    return directory / f"{name}.pt"


def load_network(directory: str | Path, name: str) -> tuple[dict[str, Tensor], dict[str, Any]]:
    """Read what :func:`save_network` wrote: ``(state, meta)``."""
    directory = Path(directory)
    meta: dict[str, Any] = json.loads((directory / f"{name}.json").read_text())
    state: dict[str, Tensor] = torch.load(directory / f"{name}.pt", weights_only=True)
    return state, meta
