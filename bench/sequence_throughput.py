"""Sequence throughput: two ``simknot lifelong`` runs of one sequence, before and after.

Reads two run folders (each with its ``run.json`` and ``kb/``; ``summary.json`` where the run
finished) and prints, as JSON, per step: the wall time from the run's start until the step's
entry was stored (``entry.json``'s ``created_at``, the same clock for both runs), the ratio
after / before, and whether the step computed the same numbers: the chosen source (as the
ordinal of its entry), the stored return of seed 0's transfer run, and the chosen alignment's
Eq. 5.12 score, margin and references. Where both runs have ``summary.json`` it also compares
every seed's transfer and scratch curves. A run that was stopped early counts only the steps
it stored; ``--steps K`` compares the first K of both.

It runs nothing itself: the runs take an hour or more (commands in ``docs/results.md``).

``python -m bench.sequence_throughput --before runs/seq-a-before --after runs/seq-a-after``
"""

from __future__ import annotations

import argparse
import json
from datetime import datetime
from pathlib import Path
from typing import Any

ALIGNMENT_NUMBERS = ("margin", "score_std", "reference_scores")


def stored_steps(run: Path) -> list[dict[str, Any]]:
    """The run's entries in step order, with the seconds from its start to each one."""
    started = datetime.fromisoformat(json.loads((run / "run.json").read_text())["created_at"])
    steps = []
    for directory in sorted((run / "kb" / "entries").iterdir()):
        meta = json.loads((directory / "entry.json").read_text())
        seconds = (datetime.fromisoformat(meta["created_at"]) - started).total_seconds()
        chosen = meta.get("transferred_from")
        steps.append({
            "task": meta.get("name"), "stored_after_s": round(seconds, 1),
            "chosen": None if chosen is None else int(chosen.split("-")[0]),
            "final_return": meta.get("final_return"),
            "alignment": {k: (meta.get("alignment") or {}).get(k) for k in ALIGNMENT_NUMBERS},
        })  # fmt: skip
    return steps


def curves(run: Path) -> list[dict[str, Any]] | None:
    """Each step's transfer and scratch curves, if the run wrote ``summary.json``."""
    path = run / "summary.json"
    if not path.exists():
        return None
    return [
        {"curve": s["curve"], "scratch_curve": s["scratch_curve"],
         "baseline": s["metrics"].get("baseline"), "ratio": s["metrics"].get("total_reward_ratio")}
        for s in json.loads(path.read_text())["steps"]
    ]  # fmt: skip


def compare(before: Path, after: Path, steps: int | None) -> dict[str, Any]:
    """The comparison, as printed."""
    old, new = stored_steps(before), stored_steps(after)
    count = min(len(old), len(new)) if steps is None else steps
    if count > min(len(old), len(new)):
        raise SystemExit(f"only {min(len(old), len(new))} steps were stored by both runs")
    rows = []
    for o, n in zip(old[:count], new[:count], strict=True):
        same = {key: o[key] == n[key] for key in ("task", "chosen", "final_return", "alignment")}
        step_before = o["stored_after_s"] - (rows[-1]["before_s"] if rows else 0.0)
        step_after = n["stored_after_s"] - (rows[-1]["after_s"] if rows else 0.0)
        rows.append({
            "task": n["task"], "before_s": o["stored_after_s"], "after_s": n["stored_after_s"],
            "step_before_s": round(step_before, 1), "step_after_s": round(step_after, 1),
            "step_ratio": round(step_after / step_before, 3), "same": same,
        })  # fmt: skip
    report: dict[str, Any] = {
        "before": str(before), "after": str(after), "steps": rows,
        "wall_before_s": rows[-1]["before_s"], "wall_after_s": rows[-1]["after_s"],
        "ratio": round(rows[-1]["after_s"] / rows[-1]["before_s"], 3),
        "all_same": all(all(r["same"].values()) for r in rows),
    }  # fmt: skip
    old_curves, new_curves = curves(before), curves(after)
    if new_curves is not None:
        report["baseline_sources"] = [c["baseline"] for c in new_curves[:count]]
    if old_curves is not None and new_curves is not None:
        report["curves_same"] = [
            o["curve"] == n["curve"] and o["scratch_curve"] == n["scratch_curve"]
            for o, n in zip(old_curves[:count], new_curves[:count], strict=True)
        ]
    return report


def main() -> None:
    """Parse the arguments, compare, print the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="the earlier run folder")
    parser.add_argument("--after", type=Path, required=True, help="the later run folder")
    parser.add_argument("--steps", type=int, default=None, help="compare the first K steps")
    args = parser.parse_args()
    print(json.dumps(compare(args.before, args.after, args.steps), indent=2))


if __name__ == "__main__":
    main()
