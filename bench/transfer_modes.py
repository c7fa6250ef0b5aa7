r"""The transfer slot's modes against each other and against scratch, on one target.

For one target and one knowledge base, runs plain SAC (``sac``, the scratch reference) and
SimKnoT in each ``--modes`` (``budget.transfer_mode``), all ``--seeds`` stacked, at the
``--budget`` profile, and reports per mode and seed:

* Eq. 6.1 against the scratch run of the same seed, and Welch's t-test of the two areas;
* ``start_return``: the first evaluation after the transfer period starts (a warm start's
  jumpstart), beside the chosen source's stored return and the trivial policies' (random,
  constant; :mod:`workers.core.transfer.skill_check`);
* the final evaluation, against scratch's;
* the judge's verdicts (every candidate's Eq. 5.12 score beside its return), the warm starts,
  and each run's wall time and phase seconds (the mode's cost).

Each run is written to ``OUT/<mode>.json`` as soon as it ends and is not run again, so a long
comparison resumes where it stopped; the summary is printed as one JSON document (and written
to ``OUT/summary.json``)::

    nice python -m bench.transfer_modes --kb runs/modes/kb --target HalfCheetah-v5 \
        --seeds 0,1,2 --out runs/modes/halfcheetah
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy import stats

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.metrics import total_reward, total_reward_ratio
from workers.core.run_info import run_metadata
from workers.core.transfer import TransferRequest, run_transfer
from workers.core.transfer.mode_names import TRANSFER_MODES
from workers.core.transfer.simknot import TransferResult

SCRATCH = "scratch"


def _budget(profile: str | dict[str, Any], mode: str | None) -> str | dict[str, Any]:
    values = {"profile": profile} if isinstance(profile, str) else dict(profile)
    return values if mode is None else {**values, "transfer_mode": mode}


def record_of(result: TransferResult, seconds: float) -> dict[str, Any]:
    """What one run contributes: each seed's curve, the phases, the judge, the warm starts."""
    curve = result.trainer.curve
    summary = result.summary()
    return {
        "steps": list(curve.steps),
        "curves": curve.mean_returns().T.tolist(),  # (seeds, points)
        "phases": summary["phases"],
        "chosen": result.chosen,
        "plans": summary["plans"],
        "judge": summary["judge"],
        "warm_start": summary["warm_start"],
        "skill_check": summary["skill_check"],
        "seconds": seconds,
    }


def _run(
    target: TaskSpec, kb: KnowledgeBase, mode: str | None, budget: Any, seeds: list[int]
) -> dict[str, Any]:
    started = time.perf_counter()
    method = "sac" if mode is None else "simknot"
    entries = [] if mode is None else kb.entries("continuous")
    result = run_transfer(TransferRequest(target, entries, method, _budget(budget, mode), seeds))
    try:
        return record_of(result, time.perf_counter() - started)
    finally:
        result.trainer.close()


def _transfer_start(record: dict[str, Any]) -> int | None:
    for phase in record["phases"]:
        if phase["name"] == "transfer":
            return int(phase["start_step"])
    return None


def compare(
    record: dict[str, Any], scratch: dict[str, Any], source_returns: dict[str, float]
) -> dict[str, Any]:
    """One mode's numbers against scratch, per seed and summed up."""
    steps = record["steps"]
    areas = [total_reward(steps, c) for c in record["curves"]]
    scratch_areas = [total_reward(scratch["steps"], c) for c in scratch["curves"]]
    ratios = []
    for area, base, curve in zip(areas, scratch_areas, scratch["curves"], strict=True):
        scale = float(np.abs(curve).max()) * (steps[-1] - steps[0])
        ratios.append(total_reward_ratio(area, base, scale))
    start = _transfer_start(record)
    start_returns = None
    if start is not None:
        index = next(i for i, s in enumerate(steps) if s > start)  # after the set-up
        start_returns = [float(c[index]) for c in record["curves"]]
    welch = stats.ttest_ind(areas, scratch_areas, equal_var=False) if len(areas) >= 2 else None
    chosen_returns = [
        None if entry is None else source_returns.get(entry) for entry in record["chosen"]
    ]
    known = [r for r in ratios if r is not None]
    return {
        "eq61": ratios,
        "eq61_mean": float(np.mean(known)) if known else None,
        "eq61_std": float(np.std(known)) if known else None,
        "welch_p": None if welch is None else float(welch.pvalue),
        "start_returns": start_returns,
        "source_returns": chosen_returns,
        "final_returns": [float(c[-1]) for c in record["curves"]],
        "scratch_final_returns": [float(c[-1]) for c in scratch["curves"]],
        "seconds": record["seconds"],
        "scratch_seconds": scratch["seconds"],
        "judge_kept": None
        if record["judge"] is None
        else [None if v["refused"] else v["candidates"][v["chosen"]] for v in record["judge"]],
        "warm_start": record["warm_start"],
        "references": None
        if record["skill_check"] is None
        else {k: v["mean"] for k, v in record["skill_check"]["references"].items()},
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run (or resume) the comparison and print its summary."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kb", type=Path, required=True)
    parser.add_argument("--target", required=True, help="a Gymnasium env id")
    parser.add_argument("--reward", default="default")
    parser.add_argument("--modes", default=",".join(TRANSFER_MODES))
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--budget", default="cpu", help="a profile or a JSON object")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    budget: Any = json.loads(args.budget) if args.budget.lstrip().startswith("{") else args.budget
    seeds = [int(s) for s in args.seeds.split(",")]
    target = TaskSpec(args.target, reward=args.reward)
    kb = KnowledgeBase(args.kb)
    args.out.mkdir(parents=True, exist_ok=True)
    records: dict[str, dict[str, Any]] = {}
    for mode in [SCRATCH, *args.modes.split(",")]:
        path = args.out / f"{mode}.json"
        if not path.exists():
            record = _run(target, kb, None if mode == SCRATCH else mode, budget, seeds)
            path.write_text(json.dumps(record))
        records[mode] = json.loads(path.read_text())
    sources = {e.id: e.meta.get("final_return") for e in kb.entries("continuous")}
    summary = {
        "target": args.target,
        "reward": args.reward,
        "budget": budget,
        "seeds": seeds,
        "sources": sources,
        "modes": {
            mode: compare(record, records[SCRATCH], sources)
            for mode, record in records.items()
            if mode != SCRATCH
        },
        "run": run_metadata(),
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
