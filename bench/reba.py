"""Benchmark: ReBA alignment, neighbour index and Eq. 5.12 at the seed's data sizes.

Real MuJoCo data (``bench/support/realistic_data.py``, ``policy_rollouts``): the source is
HalfCheetah-v5, 1,000,000 rows (a 60k-step SAC run's replay data, then rollouts of its trained
policy with per-episode action noise; 17-dim states, 6-dim actions); the target is Hopper-v5,
50,000 rows the same way (a 20k-step run; 11-dim states, 3-dim actions). Measures:

* neighbour precompute (k = 2) of the source's and the target's states and actions, as
  ``prepare`` runs it (the HNSW graph beyond ``EXACT_MAX_ROWS``), and its recall@2 on
  2,000 random source rows against brute force;
* reward pair matching (Eq. 5.10);
* one epoch of state + action alignment (Table A.2 settings), for 1M and for 100k source rows;
* the issue's goal: the 1M source's index plus one ReBA epoch;
* Eq. 5.12 for the 50,000 target rows (models trained briefly first: their training is not
  what is timed).

Prints one JSON document. ``python -m bench.reba [--source-rows 1000000] [--threads 1]
[--device cuda]`` (``--device``: where ReBA, the models and Eq. 5.12 run; the neighbour index
and the pairing stay on the CPU).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bench.neighbours import recall, true_neighbours
from bench.support.realistic_data import policy_rollouts
from workers.core.envs import TaskSpec
from workers.core.knowledge import prepare, train_source_models
from workers.core.models import ModelConfig
from workers.core.nn.device import describe_device, resolve_device
from workers.core.reba.alignment import AlignmentSide, train_alignment
from workers.core.reba.config import ReBAConfig
from workers.core.reba.neighbours import NeighbourIndex, build_neighbour_index
from workers.core.reba.pairing import pair_by_nearest_reward
from workers.core.similarity import dynamics_similarity
from workers.core.transfer.pairwise import train_target_models


def timed(fn: Any) -> tuple[Any, float]:
    started = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source-rows", type=int, default=1_000_000)
    parser.add_argument("--small-source-rows", type=int, default=100_000)
    parser.add_argument("--target-rows", type=int, default=50_000)
    parser.add_argument("--threads", type=int, default=1, help="torch and index threads")
    parser.add_argument("--work", type=Path, default=Path("/work/data/realistic"))
    parser.add_argument(
        "--device", default="cpu", help="where ReBA, the models and Eq. 5.12 run (cpu, cuda, auto)"
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    report: dict[str, Any] = {
        "threads": args.threads,
        "device": describe_device(resolve_device(args.device)),
        "source_rows": args.source_rows,
        "target_rows": args.target_rows,
    }

    source_data, report["generate_seconds"] = timed(
        lambda: policy_rollouts(args.work, TaskSpec("HalfCheetah-v5"), 60_000, args.source_rows)
    )
    target_data = policy_rollouts(args.work, TaskSpec("Hopper-v5"), 20_000, args.target_rows)
    source, report["neighbours_source_seconds"] = timed(
        lambda: prepare(source_data, k=2, workers=args.threads)
    )
    target, report["neighbours_target_seconds"] = timed(
        lambda: prepare(target_data, k=2, workers=args.threads)
    )
    assert source.state_neighbours is not None
    queries = np.random.default_rng(1).choice(len(source), 2_000, replace=False)
    report["source_index"] = {
        "exact": source.state_neighbours.exact,
        "recall_at_2_states": recall(
            source.state_neighbours.indices[queries], true_neighbours(source.obs, queries)
        ),
    }

    pairs, report["pairing_seconds"] = timed(
        lambda: pair_by_nearest_reward(source.rewards, target.rewards)
    )
    report["n_pairs"] = len(pairs[0])
    config = replace(ReBAConfig(), epochs=1, device=args.device)

    def one_epoch(src_rows: int) -> tuple[dict[str, float], tuple[Any, Any]]:
        sub = slice(0, src_rows)
        rewards = source.rewards[sub]
        sub_pairs = pair_by_nearest_reward(rewards, target.rewards)

        def side(points: np.ndarray, index: NeighbourIndex) -> AlignmentSide:
            if src_rows == len(source):
                return AlignmentSide(points, rewards, index)
            return AlignmentSide(
                points[sub], rewards, build_neighbour_index(points[sub], 2, args.threads)
            )

        assert source.state_neighbours is not None and source.action_neighbours is not None
        assert target.state_neighbours is not None and target.action_neighbours is not None
        src_states = side(source.obs, source.state_neighbours)
        src_actions = side(source.actions, source.action_neighbours)
        (state_alignment, _), states_s = timed(
            lambda: train_alignment(
                src_states,
                AlignmentSide(target.obs, target.rewards, target.state_neighbours),
                sub_pairs,
                config,
            )
        )
        (action_alignment, _), actions_s = timed(
            lambda: train_alignment(
                src_actions,
                AlignmentSide(target.actions, target.rewards, target.action_neighbours),
                sub_pairs,
                config,
            )
        )
        one_epoch.alignments = (state_alignment, action_alignment)  # type: ignore[attr-defined]
        return {
            "states_seconds": states_s,
            "actions_seconds": actions_s,
            "epoch_seconds": states_s + actions_s,
            "pairs": len(sub_pairs[0]),
        }

    report["epoch_small"] = {
        "source_rows": args.small_source_rows,
        **one_epoch(args.small_source_rows),
    }
    report["epoch_full"] = {"source_rows": args.source_rows, **one_epoch(args.source_rows)}
    state_alignment, action_alignment = one_epoch.alignments  # type: ignore[attr-defined]

    models = ModelConfig(epochs=1, patience=None, device=args.device)
    source_models = train_source_models(source, models, 0)
    target_models = train_target_models(target, models, 0)
    result, report["similarity_seconds"] = timed(
        lambda: dynamics_similarity(
            target, state_alignment, action_alignment, source_models, target_models, 10
        )
    )
    report["similarity"] = result.to_dict()
    report["index_plus_one_epoch_seconds"] = (
        report["neighbours_source_seconds"]
        + report["neighbours_target_seconds"]
        + report["pairing_seconds"]
        + report["epoch_full"]["epoch_seconds"]
    )
    report["goals"] = {
        "index_plus_one_epoch_1m_under_300s": report["index_plus_one_epoch_seconds"] <= 300,
        "similarity_50k_under_10s": report["similarity_seconds"] <= 10,
        "source_recall_at_least_0.95": report["source_index"]["recall_at_2_states"] >= 0.95,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
