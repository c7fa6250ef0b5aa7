"""pandas DataFrames of SimKnoT's records, from the service's JSON or an offline folder's.

The functions take plain JSON values (what the API returns, or what ``simknot lifelong``
wrote), so the client and :func:`simknot.load_folder` build the same frames. pandas is
imported only here, and only when a frame is asked for (``pip install 'simknot[notebook]'``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

if TYPE_CHECKING:
    import pandas as pd

CURVE_COLUMNS = ("task", "position", "method", "seed", "run_id", "phase", "step", "return")
STEP_COLUMNS = (
    "position", "task", "status", "source_entry_id", "source_task", "score", "margin",
    "total_reward_ratio", "jumpstart", "asymptotic_return", "forgetting",
)  # fmt: skip


def _pandas() -> Any:
    try:
        import pandas
    except ImportError:
        raise ImportError(
            "DataFrames need pandas: pip install 'simknot[notebook]' (or pandas)"
        ) from None
    return pandas


class CurveRun(NamedTuple):
    """One learning curve of a sequence: which step, which learner, which seed."""

    run_id: int
    task: str
    position: int
    method: str
    seed: int


def similarity_frame(matrix: Mapping[str, Any]) -> pd.DataFrame:
    """A similarity matrix as targets (rows) × sources (columns), labelled by task name."""
    pandas = _pandas()
    frame = pandas.DataFrame(
        matrix["values"],
        index=pandas.Index([r["label"] for r in matrix["rows"]], name="target"),
        columns=pandas.Index([c["label"] for c in matrix["columns"]], name="source"),
        dtype=float,
    )
    return frame


def _entry_tasks(sequence: Mapping[str, Any]) -> dict[int, str]:
    """Entry id → the name of the task whose step stored it."""
    return {s["entry_id"]: s["task_name"] for s in sequence["steps"] if s.get("entry_id")}


def _forgetting(metrics: Mapping[str, Any]) -> float | None:
    """The mean change of the older entries' returns this step measured (``None``: none)."""
    changes = [r["change"] for r in metrics.get("forgetting") or [] if r.get("change") is not None]
    return sum(changes) / len(changes) if changes else None


def steps_frame(sequence: Mapping[str, Any]) -> pd.DataFrame:
    """One row per step: task, source, score, margin, Eq. 6.1, jumpstart and forgetting.

    ``source_task`` names the task whose step stored the chosen entry; ``forgetting`` is the
    mean change of the older entries' returns that the step measured.
    """
    names = _entry_tasks(sequence)
    rows = []
    for step in sequence["steps"]:
        metrics = step.get("metrics") or {}
        source = step.get("source_entry_id")
        details = (step.get("similarity_details") or {}).get(str(source)) or {}
        rows.append({
            "position": step["position"],
            "task": step["task_name"],
            "status": step["status"],
            "source_entry_id": source,
            "source_task": names.get(source) if source is not None else None,
            "score": (step.get("similarity") or {}).get(str(source)),
            "margin": details.get("margin"),
            "total_reward_ratio": step.get("total_reward_ratio"),
            "jumpstart": metrics.get("jumpstart"),
            "asymptotic_return": metrics.get("asymptotic_return"),
            "forgetting": _forgetting(metrics),
        })  # fmt: skip
    return _pandas().DataFrame(rows, columns=list(STEP_COLUMNS))


def sequence_runs(sequence: Mapping[str, Any]) -> list[CurveRun]:
    """Every step's transfer runs (the sequence's method) and scratch runs (``sac``).

    Each step lists its scratch reference as Eq. 6.1 read it: a step with nothing to transfer
    from learned from scratch, so its transfer runs are its scratch runs too; a step that
    reused an earlier step's baseline lists that step's runs.
    """
    seeds = list(sequence["seeds"])
    runs: list[CurveRun] = []
    for step in sequence["steps"]:
        metrics = step.get("metrics") or {}
        for method, key in ((sequence["method"], "transfer_run_ids"), ("sac", "baseline_run_ids")):
            for seed, run_id in zip(seeds, metrics.get(key) or [], strict=False):
                runs.append(CurveRun(run_id, step["task_name"], step["position"], method, seed))
    return runs


def step_phases(sequence: Mapping[str, Any]) -> dict[int, list[tuple[str, int, int]]]:
    """Position → the transfer run's phases as ``(name, first step, last step)``."""
    phases: dict[int, list[tuple[str, int, int]]] = {}
    for step in sequence["steps"]:
        found = (step.get("metrics") or {}).get("phases") or []
        phases[step["position"]] = [
            (p["name"], int(p.get("start_step", 0)), int(p.get("end_step", 0))) for p in found
        ]
    return phases


def _phase_at(phases: Sequence[tuple[str, int, int]], step: int) -> str | None:
    for name, first, last in phases:
        if first < step <= last or (step == 0 and first == 0):
            return name
    return None


def curves_frame(
    runs: Sequence[CurveRun],
    points: Mapping[int, Sequence[Mapping[str, Any]]],
    phases: Mapping[int, Sequence[tuple[str, int, int]]] | None = None,
) -> pd.DataFrame:
    """Learning curves, long: one row per point of each run (columns ``CURVE_COLUMNS``).

    ``phase`` is the transfer run's phase at that env step (``sampling``, ``transfer``,
    ``training``...); a scratch run's points get the same labels, for comparison.
    """
    rows = []
    for run in runs:
        own = (phases or {}).get(run.position, [])
        for point in points.get(run.run_id, []):
            step = int(point["step"])
            rows.append((run.task, run.position, run.method, run.seed, run.run_id,
                         _phase_at(own, step), step, float(point["value"])))  # fmt: skip
    return _pandas().DataFrame(rows, columns=list(CURVE_COLUMNS))


def entries_frame(
    entries: Sequence[Mapping[str, Any]], task_names: Mapping[int, str] | None = None
) -> pd.DataFrame:
    """Knowledge-base entries, one row each (``task`` from ``task_names`` where known)."""
    pandas = _pandas()
    rows = [
        {"entry_id": e["id"], "task_id": e.get("task_id"),
         "task": (task_names or {}).get(e["task_id"]) if "task_id" in e else None,
         "kind": e.get("kind"),
         "n_transitions": e.get("n_transitions"), "final_return": e.get("final_return"),
         "created_at": e.get("created_at")}
        for e in entries
    ]  # fmt: skip
    columns = ["entry_id", "task_id", "task", "kind", "n_transitions", "final_return"]
    return pandas.DataFrame(rows, columns=[*columns, "created_at"])


MATRIX_COLUMNS = (
    "target", "source", "similarity", "similarity_std", "realised", "realised_std", "margin",
    "collapsed", "transferred_return", "random_return", "constant_return",
    "seeds_beating_trivial", "chosen", "best",
)  # fmt: skip


def transfer_matrix_frame(matrix: Mapping[str, Any]) -> pd.DataFrame:
    """A realised-transfer matrix, long: one row per (target, forced source) cell.

    ``similarity`` is Eq. 5.12 and ``realised`` Eq. 6.1 against the target's scratch run
    (each ± its std over seeds); ``transferred_return`` is what the source's policy did in
    the transfer period, beside a uniform-random and a constant policy's returns on the same
    target; ``chosen`` marks the source the similarity ranks first, ``best`` the one that
    realised the most. ``matrix`` is a ``transfer-matrix`` job's result or what
    ``simknot experiment transfer-matrix`` wrote.
    """
    rows = []
    for row in matrix["rows"]:
        for source, cell in row["cells"].items():
            references = cell.get("reference_returns") or {}
            rows.append({
                "target": row["target"], "source": source,
                **{k: cell.get(k) for k in ("similarity", "similarity_std", "realised",
                                            "realised_std", "margin", "collapsed",
                                            "transferred_return", "seeds_beating_trivial")},
                "random_return": references.get("random"),
                "constant_return": references.get("constant"),
                "chosen": source == row.get("chosen"), "best": source == row.get("best"),
            })  # fmt: skip
    return _pandas().DataFrame(rows, columns=list(MATRIX_COLUMNS))
