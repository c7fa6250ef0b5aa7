"""Sequence throughput: two ``simknot lifelong`` runs of one sequence, before and after.

Reads two run folders (each with its ``run.json`` and ``kb/``; ``summary.json`` where the run
finished) and prints, as JSON, per step: the wall time from the run's start until the step's
entry was stored (``entry.json``'s ``created_at``, the same clock for both runs), the ratio
after / before, and whether the step computed the same numbers: the chosen source (as the
ordinal of its entry), the stored return of seed 0's transfer run, and the chosen alignment's
Eq. 5.12 score, margin and references. Where both runs have ``summary.json`` it also compares
every seed's transfer and scratch curves. A run that was stopped early counts only the steps
it stored; ``--steps K`` compares the first K of both.

A sequence may be run in segments, a later run going on with an earlier one's knowledge base
(``simknot lifelong --kb``): give the segments' folders in order (``--before A1 A2 --after B1
B2``). A segment's steps are the entries its knowledge base (``run.json``'s ``kb``) gained
after the segment started, and its times follow the previous segment's last stored step.

The before side may also be an earlier report of this script (``--before-report``): its
per-step times are taken as they were measured, and the numbers are not compared (that report
says whether they were the same then). ``--cpu`` reads what ``bench/cpu_sampler.sh`` logged
while the after run ran and adds the busy and idle core-seconds of each step and of the whole
run: where the cores went idle.

It runs nothing itself: the runs take an hour or more (commands in ``docs/results.md``).

``python -m bench.sequence_throughput --before runs/seq-a-before --after runs/seq-a-after``
"""

from __future__ import annotations

import argparse
import json
import os
from datetime import datetime
from pathlib import Path
from typing import Any

ALIGNMENT_NUMBERS = ("margin", "score_std", "reference_scores")


def started_at(run: Path) -> datetime:
    """When the run started (its ``run.json``)."""
    return datetime.fromisoformat(json.loads((run / "run.json").read_text())["created_at"])


def stored_steps(run: Path, until: datetime | None = None) -> list[dict[str, Any]]:
    """The entries the run stored, in step order, with the seconds from its start to each.

    Entries its knowledge base held before it started (a continued sequence), or gained at
    or after ``until`` (a later segment's), are not its.
    """
    record = json.loads((run / "run.json").read_text())
    started = datetime.fromisoformat(record["created_at"])
    kb = Path(record["kb"]) if record.get("kb") else run / "kb"
    steps = []
    for directory in sorted((kb / "entries").iterdir()):
        meta = json.loads((directory / "entry.json").read_text())
        created = datetime.fromisoformat(meta["created_at"])
        seconds = (created - started).total_seconds()
        if seconds < 0 or (until is not None and created >= until):
            continue
        chosen = meta.get("transferred_from")
        steps.append({
            "task": meta.get("name"), "stored_after_s": round(seconds, 1),
            "chosen": None if chosen is None else int(chosen.split("-")[0]),
            "final_return": meta.get("final_return"),
            "alignment": {k: (meta.get("alignment") or {}).get(k) for k in ALIGNMENT_NUMBERS},
        })  # fmt: skip
    return steps


def same_alignment(old: dict[str, Any], new: dict[str, Any]) -> bool:
    """Whether the after run stored every alignment number the before run stored, unchanged.

    A reference score the after code computes and the before code did not (e.g. the identity
    candidate, ``identity_env``) is not a changed number: ``added_references`` lists it.
    """
    old_refs, new_refs = old.get("reference_scores") or {}, new.get("reference_scores") or {}
    return all(
        old.get(k) == new.get(k) for k in ALIGNMENT_NUMBERS if k != "reference_scores"
    ) and all(key in new_refs and new_refs[key] == value for key, value in old_refs.items())


def added_references(old: dict[str, Any] | None, new: dict[str, Any]) -> list[str]:
    """The reference scores only the after run stored (none where the before side is a report)."""
    if not old:
        return []
    return sorted(set(new.get("reference_scores") or {}) - set(old.get("reference_scores") or {}))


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


def segments_steps(runs: list[Path]) -> list[dict[str, Any]]:
    """The stored steps of a sequence run in segments, timed from the first one's start."""
    steps: list[dict[str, Any]] = []
    for index, run in enumerate(runs):
        offset = steps[-1]["stored_after_s"] if steps else 0.0
        until = started_at(runs[index + 1]) if index + 1 < len(runs) else None
        steps += [
            {**step, "stored_after_s": round(step["stored_after_s"] + offset, 1)}
            for step in stored_steps(run, until)
        ]
    return steps


def segments_curves(runs: list[Path]) -> list[dict[str, Any]] | None:
    """Every segment's curves in order (``None`` if one has no ``summary.json``)."""
    parts = [curves(run) for run in runs]
    if any(part is None for part in parts):
        return None
    return [step for part in parts for step in part or []]


def reported_steps(report: Path) -> list[dict[str, Any]]:
    """The before side of an earlier report, as :func:`segments_steps` gives a run's."""
    rows = json.loads(report.read_text())["steps"]
    return [{"task": row["task"], "stored_after_s": row["before_s"]} for row in rows]


def cpu_use(samples: Path, started: datetime, ends: list[float]) -> dict[str, Any]:
    """Busy and idle core-seconds of each step and of the whole run, from the sampler's log.

    Args:
        samples: Lines ``<epoch seconds> <busy jiffies> <idle jiffies>`` (all CPUs, cumulative).
        started: When the run started.
        ends: Seconds from the start to each step's end.
    """
    rows = [tuple(float(v) for v in line.split()) for line in samples.read_text().splitlines()]
    hz, origin = os.sysconf("SC_CLK_TCK"), started.timestamp()

    def at(seconds: float) -> tuple[float, float]:
        """The counters at the last sample taken by ``seconds`` after the start."""
        before = [row for row in rows if row[0] <= origin + seconds] or rows[:1]
        return before[-1][1], before[-1][2]

    steps, previous = [], at(0.0)
    for end in ends:
        now = at(end)
        steps.append({"busy_core_s": round((now[0] - previous[0]) / hz, 1),
                      "idle_core_s": round((now[1] - previous[1]) / hz, 1)})  # fmt: skip
        previous = now
    busy = round(sum(step["busy_core_s"] for step in steps), 1)
    idle = round(sum(step["idle_core_s"] for step in steps), 1)
    return {"steps": steps, "busy_core_s": busy, "idle_core_s": idle}


def compare(
    before: list[Path],
    after: list[Path],
    steps: int | None,
    before_report: Path | None = None,
    cpu: Path | None = None,
) -> dict[str, Any]:
    """The comparison, as printed (each side: one run folder, or its segments in order).

    ``before_report``: an earlier report whose before side is this one's (``before`` unused).
    ``cpu``: the CPU sampler's log of the after run.
    """
    old = reported_steps(before_report) if before_report else segments_steps(before)
    new = segments_steps(after)
    count = min(len(old), len(new)) if steps is None else steps
    if count > min(len(old), len(new)):
        raise SystemExit(f"only {min(len(old), len(new))} steps were stored by both runs")
    rows: list[dict[str, Any]] = []
    for o, n in zip(old[:count], new[:count], strict=True):
        same: dict[str, bool | None] = {
            key: (o[key] == n[key]) if key in o else None
            for key in ("task", "chosen", "final_return")
        }
        same["alignment"] = (
            same_alignment(o["alignment"], n["alignment"]) if o.get("alignment") else None
        )
        step_before = o["stored_after_s"] - (rows[-1]["before_s"] if rows else 0.0)
        step_after = n["stored_after_s"] - (rows[-1]["after_s"] if rows else 0.0)
        rows.append({
            "task": n["task"], "before_s": o["stored_after_s"], "after_s": n["stored_after_s"],
            "step_before_s": round(step_before, 1), "step_after_s": round(step_after, 1),
            "step_ratio": round(step_after / step_before, 3), "same": same,
            "added_references": added_references(o.get("alignment"), n["alignment"]),
        })  # fmt: skip
    compared = [value for r in rows for value in r["same"].values() if value is not None]
    report: dict[str, Any] = {
        "before": [str(before_report)] if before_report else [str(run) for run in before],
        "after": [str(run) for run in after],
        "steps": rows,
        "wall_before_s": rows[-1]["before_s"], "wall_after_s": rows[-1]["after_s"],
        "ratio": round(rows[-1]["after_s"] / rows[-1]["before_s"], 3),
        "all_same": None if before_report else all(compared),
    }  # fmt: skip
    if cpu is not None:
        report["cpu"] = cpu_use(cpu, started_at(after[0]), [r["after_s"] for r in rows])
    old_curves = None if before_report else segments_curves(before)
    new_curves = segments_curves(after)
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
    sides = parser.add_mutually_exclusive_group(required=True)
    sides.add_argument("--before", type=Path, nargs="+", help="the earlier run (its segments)")
    sides.add_argument(
        "--before-report", type=Path, help="an earlier report of this script: its before side"
    )
    parser.add_argument(
        "--after", type=Path, nargs="+", required=True, help="the later run (its segments)"
    )
    parser.add_argument("--steps", type=int, default=None, help="compare the first K steps")
    parser.add_argument("--cpu", type=Path, default=None, help="bench/cpu_sampler.sh's log")
    args = parser.parse_args()
    report = compare(args.before or [], args.after, args.steps, args.before_report, args.cpu)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
