"""Benchmark: ReBA alignment, neighbour index and Eq. 5.12 at the seed's data sizes.

Synthetic data shaped like HalfCheetah: 17-dim states and 6-dim actions along smooth
trajectories (1,000-step episodes of random sinusoid mixtures plus a random walk), rewards a
smooth function of state and action; 1,000,000 source rows and 50,000 target rows. Measures:

* neighbour precompute (k = 2) of the source's states and actions, exact k-d tree;
* recall of the approximate index (used beyond ``EXACT_MAX_ROWS``) against the exact one;
* reward pair matching (Eq. 5.10);
* one epoch of state + action alignment (Table A.2 settings), for 1M and for 100k source rows;
* Eq. 5.12 for the 50,000 target rows (models trained briefly first: their training is not
  what is timed).

Prints one JSON document. ``python bench/reba.py [--source-rows 1000000] [--threads 1]``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from typing import Any

import numpy as np
import torch

from workers.core.dataset import Dataset
from workers.core.envs.factory import SpaceInfo
from workers.core.knowledge import prepare, train_source_models
from workers.core.models import ModelConfig
from workers.core.reba.alignment import AlignmentSide, train_alignment
from workers.core.reba.config import ReBAConfig
from workers.core.reba.neighbours import NeighbourIndex, build_neighbour_index
from workers.core.reba.pairing import pair_by_nearest_reward
from workers.core.similarity import dynamics_similarity
from workers.core.transfer.pairwise import train_target_models

OBS_DIM, ACT_DIM, EPISODE = 17, 6, 1000


def smooth_trajectories(rows: int, seed: int) -> Dataset:
    """HalfCheetah-shaped transitions along smooth random trajectories."""
    rng = np.random.default_rng(seed)
    t = np.arange(rows) % EPISODE
    episode = np.arange(rows) // EPISODE
    n_episodes = episode[-1] + 1
    dims = OBS_DIM + ACT_DIM
    freq = rng.uniform(0.005, 0.08, (n_episodes, dims))
    phase = rng.uniform(0, 2 * np.pi, (n_episodes, dims))
    amp = rng.uniform(0.3, 1.5, (n_episodes, dims))
    signal = amp[episode] * np.sin(freq[episode] * t[:, None] + phase[episode])
    walk = np.cumsum(rng.normal(0, 0.02, (rows, dims)), axis=0)
    walk -= np.repeat(walk[np.r_[0, np.flatnonzero(t == 0)[1:]]], EPISODE, axis=0)[:rows]
    values = (signal + walk).astype(np.float32)
    obs = values[:, :OBS_DIM] * 3.0
    actions = np.tanh(values[:, OBS_DIM:]).astype(np.float32)
    next_obs = np.roll(obs, -1, axis=0)
    rewards = (np.tanh(obs[:, 8]) - 0.1 * np.square(actions).sum(1)).astype(np.float32)
    done = t == EPISODE - 1
    data = Dataset(obs, actions, rewards, next_obs, np.zeros(rows, bool), done)
    inf = (float("inf"),) * OBS_DIM
    return data.with_bounds(
        SpaceInfo("box", (OBS_DIM,), low=tuple(-v for v in inf), high=inf),
        SpaceInfo("box", (ACT_DIM,), low=(-1.0,) * ACT_DIM, high=(1.0,) * ACT_DIM),
    )


def timed(fn: Any) -> tuple[Any, float]:
    started = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - started


def recall(approx: np.ndarray, exact: np.ndarray) -> float:
    hits = sum(len(set(a) & set(e)) for a, e in zip(approx, exact, strict=True))
    return hits / exact.size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source-rows", type=int, default=1_000_000)
    parser.add_argument("--small-source-rows", type=int, default=100_000)
    parser.add_argument("--target-rows", type=int, default=50_000)
    parser.add_argument("--threads", type=int, default=1, help="torch and k-d tree threads")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    report: dict[str, Any] = {
        "threads": args.threads,
        "source_rows": args.source_rows,
        "target_rows": args.target_rows,
    }

    source_data, report["generate_seconds"] = timed(
        lambda: smooth_trajectories(args.source_rows, 0)
    )
    target_data = smooth_trajectories(args.target_rows, 1)
    source, report["neighbours_source_seconds"] = timed(
        lambda: prepare(source_data, k=2, workers=args.threads)
    )
    target, report["neighbours_target_seconds"] = timed(
        lambda: prepare(target_data, k=2, workers=args.threads)
    )

    sample = source.obs[:200_000]
    exact = build_neighbour_index(sample, 2, args.threads)
    approx, approx_seconds = timed(
        lambda: build_neighbour_index(sample, 2, args.threads, exact_max_rows=0)
    )
    report["approximate_index"] = {
        "rows": len(sample),
        "seconds": approx_seconds,
        "exact": approx.exact,
        "recall_at_2": recall(approx.indices, exact.indices),
    }

    pairs, report["pairing_seconds"] = timed(
        lambda: pair_by_nearest_reward(source.rewards, target.rewards)
    )
    report["n_pairs"] = len(pairs[0])
    config = replace(ReBAConfig(), epochs=1)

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

    models = ModelConfig(epochs=1, patience=None)
    source_models = train_source_models(source, models, 0)
    target_models = train_target_models(target, models, 0)
    result, report["similarity_seconds"] = timed(
        lambda: dynamics_similarity(
            target, state_alignment, action_alignment, source_models, target_models, 10
        )
    )
    report["similarity"] = result.to_dict()
    report["goals"] = {
        "epoch_full_under_60s": report["epoch_full"]["epoch_seconds"] <= 60,
        "neighbours_1m_under_300s": report["neighbours_source_seconds"] <= 300,
        "similarity_50k_under_10s": report["similarity_seconds"] <= 10,
        "approximate_recall_at_least_0.9": report["approximate_index"]["recall_at_2"] >= 0.9,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
