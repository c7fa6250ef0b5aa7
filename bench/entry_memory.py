"""Benchmark: what bounding an entry to M transitions does to Eq. 5.12, and what it saves.

Source: HalfCheetah-v5, 1,000,000 real transitions (``bench/support/realistic_data.py``: a 60k-step
SAC run's replay data, then noisy rollouts of its trained policy). For each M it keeps the
reward-stratified subsample (``workers.core.knowledge.subsample``; M = all: the whole
dataset), consolidates it as ``KnowledgeBase.add`` does (neighbour index, source models at
the ``cpu`` budget) and scores two targets with the ``cpu`` budget's ReBA (``--reba-epochs``,
default 1, with its at least 2,000 updates) and Eq. 5.12 over ``--seeds``: HalfCheetah-v5
(the first 10,000 steps of an independent SAC run, the cpu sampling period: the source's twin)
and Hopper-v5 (10,000 rows of its rollouts). Reported
per M and target: Sim mean ± std over seeds, |ΔSim| against M = all, and the entry's size
(RAM as a worker holds it, ``.npz`` bytes on disk) and consolidation + scoring seconds.

``python -m bench.entry_memory [--sizes all,200000,50000] [--seeds 0,1]``; JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bench.shortlist import data_slice
from bench.support.realistic_data import policy_rollouts, sac_dataset
from workers.core.envs import TaskSpec
from workers.core.knowledge import prepare, train_source_models
from workers.core.knowledge.base import memory_bytes
from workers.core.knowledge.subsample import reward_stratified_rows
from workers.core.similarity import dynamics_similarity
from workers.core.transfer import align, budget_for
from workers.core.transfer.pairwise import train_target_models

CHEETAH, HOPPER = TaskSpec("HalfCheetah-v5"), TaskSpec("Hopper-v5")


def one_size(
    source_data: Any, m: int | None, targets: dict[str, Any], seeds: list[int], epochs: int
) -> Any:
    """Consolidate the M-row entry and score every target seed against it."""
    budget = budget_for({"profile": "cpu", "reba_epochs": epochs}, "HalfCheetahEnv")
    started = time.perf_counter()
    kept = source_data
    if m is not None and m < len(source_data):
        kept = source_data.take(reward_stratified_rows(source_data.rewards, m))
    source = prepare(kept)
    models = train_source_models(source, budget.model_config(), 0)
    with tempfile.TemporaryDirectory() as scratch:
        disk = kept.save(Path(scratch) / "dataset.npz").stat().st_size
    row: dict[str, Any] = {
        "rows": len(kept),
        "memory_bytes": memory_bytes(source, models),
        "dataset_disk_bytes": disk,
        "consolidation_seconds": time.perf_counter() - started,
        "targets": {},
    }
    for name, (target, target_models) in targets.items():
        begun = time.perf_counter()
        scores = []
        for seed in seeds:
            pair = align(source, target, budget.reba_config(), seed)
            scores.append(dynamics_similarity(
                target, pair.states, pair.actions, models, target_models,
                budget.similarity_actions, seed,
            ).score)  # fmt: skip
        row["targets"][name] = {
            "scores": scores,
            "mean": float(np.mean(scores)),
            "std": float(np.std(scores)),
            "seconds": time.perf_counter() - begun,
        }
    print(json.dumps({k: v for k, v in row.items() if k != "targets"}), file=sys.stderr)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="all,200000,50000")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument(
        "--reba-epochs",
        type=int,
        default=1,
        help="ReBA epochs (the cpu budget's at least 2,000 updates still apply: one epoch "
        "over 1M pairs is 1,965 updates, so every M gets about as many updates)",
    )
    parser.add_argument("--work", type=Path, default=Path("/work/data/realistic"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    seeds = [int(s) for s in args.seeds.split(",")]
    source = policy_rollouts(args.work, CHEETAH, 60_000, 1_000_000)
    budget = budget_for("cpu", "HopperEnv")
    targets = {}
    twin = sac_dataset(args.work, "halfcheetah-target-10000-seed0", CHEETAH, 10_000, 0)
    for name, data in (
        ("halfcheetah", twin),
        ("hopper", data_slice(policy_rollouts(args.work, HOPPER, 20_000, 50_000), HOPPER, 0)),
    ):
        prepared = prepare(data)
        targets[name] = (prepared, train_target_models(prepared, budget.model_config(), 0))
    sizes = [None if s == "all" else int(s) for s in args.sizes.split(",")]
    rows = [one_size(source, m, targets, seeds, args.reba_epochs) for m in sizes]
    full = rows[0]
    for row in rows:
        for name, scored in row["targets"].items():
            scored["abs_delta_vs_all"] = abs(scored["mean"] - full["targets"][name]["mean"])
    report = {"source_rows": len(source), "seeds": seeds, "reba_epochs": args.reba_epochs}
    print(json.dumps({**report, "sizes": rows}, indent=2))


if __name__ == "__main__":
    main()
