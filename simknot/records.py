"""A finished sequence as plain values, wherever it ran: the service or an offline folder.

:class:`SequenceRecord` is what the DataFrames and the exports read: the sequence's header,
its steps in the API's shape (``task_name``, ``similarity``, ``metrics`` with ``phases`` and
``forgetting``...), its similarity matrix, every learning curve with its points, and its
figures. :meth:`simknot.Client.record` builds one from the service;
:func:`load_folder` from what ``simknot lifelong`` wrote, so a notebook does not care where the
run happened.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from simknot import frames
from simknot.frames import CurveRun

if TYPE_CHECKING:
    import pandas as pd


@dataclass
class SequenceRecord:
    """One sequence's numbers and figures (see the module's docstring)."""

    name: str
    method: str
    budget: Any
    seeds: list[int]
    steps: list[dict[str, Any]]
    matrix: dict[str, Any]
    runs: list[CurveRun]
    points: dict[int, list[dict[str, Any]]]
    """Run id → its ``episode_return`` points ``[{"step", "value"}]``."""
    figures: dict[str, bytes] = field(default_factory=dict)
    """File name → PNG bytes (the heatmap, each step's curves, the Eq. 6.1 bars)."""
    summary: dict[str, Any] = field(default_factory=dict)
    id: int | None = None
    """The service's sequence id (``None``: an offline folder)."""
    source: str = ""
    """Where it was read from: the service's URL and id, or the folder."""

    def as_sequence(self) -> dict[str, Any]:
        """The header and steps in ``GET /sequences/{id}``'s shape."""
        return {"id": self.id, "name": self.name, "method": self.method,
                "budget": self.budget, "seeds": self.seeds, "steps": self.steps}  # fmt: skip

    def similarity_frame(self) -> pd.DataFrame:
        """Targets × sources (see :func:`simknot.frames.similarity_frame`)."""
        return frames.similarity_frame(self.matrix)

    def steps_frame(self) -> pd.DataFrame:
        """One row per step (see :func:`simknot.frames.steps_frame`)."""
        return frames.steps_frame(self.as_sequence())

    def curves_frame(self) -> pd.DataFrame:
        """Every learning curve, long (see :func:`simknot.frames.curves_frame`)."""
        sequence = self.as_sequence()
        return frames.curves_frame(self.runs, self.points, frames.step_phases(sequence))


def _offline_step(step: dict[str, Any], names: dict[str, str]) -> dict[str, Any]:
    """A ``summary.json`` step in the API's shape (entry ids as the folder's names)."""
    metrics = {**step.get("metrics", {}), "phases": step.get("phases", []),
               "forgetting": step.get("forgetting", [])}  # fmt: skip
    return {
        "position": step["position"], "task_name": step["task"]["name"], "status": "succeeded",
        "source_entry_id": step.get("chosen_entry"), "entry_id": step.get("entry_id"),
        "similarity": step.get("similarity") or {},
        "similarity_details": step.get("similarity_details") or {},
        "total_reward_ratio": step.get("metrics", {}).get("total_reward_ratio"),
        "metrics": metrics, "source_task": names.get(step.get("chosen_entry") or ""),
    }  # fmt: skip


def _offline_curves(
    steps: list[dict[str, Any]], method: str, seeds: list[int]
) -> tuple[list[CurveRun], dict[int, list[dict[str, Any]]]]:
    """Each step's curves as runs numbered in order (a folder has no run ids)."""
    runs: list[CurveRun] = []
    points: dict[int, list[dict[str, Any]]] = {}
    for step in steps:
        for name, label in (("curve", method), ("scratch_curve", "sac")):
            curve = step.get(name)
            if not curve:
                continue
            for index, seed in enumerate(seeds):
                run_id = len(runs) + 1
                runs.append(CurveRun(run_id, step["task"]["name"], step["position"], label, seed))
                values = curve["mean_returns_per_seed"][index]  # (seeds, points)
                points[run_id] = [
                    {"step": s, "value": v} for s, v in zip(curve["steps"], values, strict=True)
                ]
    return runs, points


def load_folder(path: str | Path) -> SequenceRecord:
    """What ``simknot lifelong --out PATH`` wrote, as a :class:`SequenceRecord`.

    Raises:
        FileNotFoundError: ``PATH/summary.json`` is missing (not a ``simknot lifelong`` run).
    """
    folder = Path(path)
    summary = json.loads((folder / "summary.json").read_text())
    raw = summary["steps"]
    names = {
        s["entry_id"]: f"{s['position']}: {s['task']['name']}" for s in raw if s.get("entry_id")
    }
    steps = [_offline_step(s, names) for s in raw]
    columns = [s["entry_id"] for s in raw[:-1] if s.get("entry_id")]
    matrix = {
        "rows": [{"label": f"{s['position']}: {s['task']['name']}"} for s in raw],
        "columns": [{"label": names[c], "entry_id": c} for c in columns],
        "values": [[(s.get("similarity") or {}).get(c) for c in columns] for s in raw],
    }
    seeds = list(summary.get("seeds", []))
    runs, points = _offline_curves(raw, summary.get("method", "simknot"), seeds)
    figures = {p.name: p.read_bytes() for p in sorted((folder / "figures").glob("*.png"))}
    return SequenceRecord(
        name=summary.get("name", folder.name), method=summary.get("method", "simknot"),
        budget=summary.get("budget"), seeds=seeds, steps=steps, matrix=matrix, runs=runs,
        points=points, figures=figures, summary=summary, source=str(folder.resolve()),
    )  # fmt: skip
