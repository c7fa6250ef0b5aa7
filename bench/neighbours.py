"""Benchmark: the k = 2 neighbour index of Eq. 5.11 on real MuJoCo states, exact and approximate.

Data: HalfCheetah-v5 transitions written by a real SAC run (its replay data) followed by
rollouts of that run's trained policy with per-episode action noise
(``bench/support/realistic_data.py``, ``policy_rollouts``): the states a long SAC run collects,
whose intrinsic dimension (principal components for 90/95/99 % of the variance, reported)
is what makes a k-d tree slow. Normalised to [0, 1] with the env's bounds where finite and
the data's elsewhere, as ``prepare`` does.

For each size: the exact k-d tree (up to ``--exact-max``), the HNSW graph as
``build_neighbour_index`` runs it beyond ``EXACT_MAX_ROWS``, and, for the choice, an IVF
index and HNSW with other settings. Recall@2 is measured on ``--queries`` random rows against
brute force over all rows, beside its trivial reference (two random rows). One thread.

``python -m bench.neighbours [--sizes 15000,30000,60000,200000,1000000] [--work DIR]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import faiss
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from bench.support.realistic_data import policy_rollouts
from workers.core.envs import TaskSpec
from workers.core.knowledge import prepare
from workers.core.reba import neighbours
from workers.core.reba.neighbours import build_neighbour_index


def principal_components(x: NDArray[np.float32], shares: tuple[float, ...]) -> dict[str, int]:
    """Components needed for each share of the variance."""
    centred = x[:: max(1, len(x) // 100_000)] - x.mean(axis=0)
    variances = np.linalg.svd(centred, compute_uv=False) ** 2
    cumulative = np.cumsum(variances) / variances.sum()
    return {f"{s:.0%}": int(np.searchsorted(cumulative, s) + 1) for s in shares}


def true_neighbours(x: NDArray[np.float32], queries: NDArray[np.int64]) -> NDArray[np.int64]:
    """Exact 2 nearest other rows of each query row, by brute force."""
    flat = faiss.IndexFlatL2(x.shape[1])
    flat.add(x)
    _, hits = flat.search(x[queries], 3)
    return np.stack([[j for j in row if j != q][:2] for q, row in zip(queries, hits, strict=True)])


def recall(found: NDArray[np.int64], truth: NDArray[np.int64]) -> float:
    """Share of the true neighbours found."""
    hits = sum(len(set(f) & set(t)) for f, t in zip(found, truth, strict=True))
    return hits / truth.size


def timed(fn: Any) -> tuple[Any, float]:
    started = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - started


def ivf_neighbours(
    x: NDArray[np.float32], queries: NDArray[np.int64], nprobe: int
) -> tuple[NDArray[np.int64], float, float]:
    """IVF-Flat with 4√n lists: (query rows' neighbours, build seconds, all-rows search seconds)."""
    nlist = int(4 * np.sqrt(len(x)))
    started = time.perf_counter()
    ivf = faiss.IndexIVFFlat(faiss.IndexFlatL2(x.shape[1]), x.shape[1], nlist)
    sample = np.random.default_rng(0).choice(len(x), min(len(x), 64 * nlist), replace=False)
    ivf.train(x[sample])
    ivf.add(x)
    build = time.perf_counter() - started
    ivf.nprobe = nprobe
    probe = min(len(x), 20_000)
    _, search = timed(lambda: ivf.search(x[:probe], 3))
    _, hits = ivf.search(x[queries], 3)
    found = np.stack([[j for j in row if j != q][:2] for q, row in zip(queries, hits, strict=True)])
    return found, build, search * len(x) / probe


def one_size(x: NDArray[np.float32], args: argparse.Namespace) -> dict[str, Any]:
    n = len(x)
    queries = np.random.default_rng(1).choice(n, min(n, args.queries), replace=False)
    truth = true_neighbours(x, queries)
    random_rows = np.random.default_rng(2).integers(0, n, truth.shape)
    row: dict[str, Any] = {"rows": n, "random_pair_recall": recall(random_rows, truth)}
    if n <= args.exact_max:
        index, seconds = timed(lambda: build_neighbour_index(x, 2, exact_max_rows=n))
        row["exact_kdtree"] = {
            "seconds": seconds,
            "recall_at_2": recall(index.indices[queries], truth),
        }
    index, seconds = timed(lambda: build_neighbour_index(x, 2, exact_max_rows=0))
    row["hnsw_default"] = {
        "seconds": seconds,
        "recall_at_2": recall(index.indices[queries], truth),
        "settings": {
            "M": neighbours.HNSW_LINKS,
            "ef_construction": neighbours.HNSW_EF_CONSTRUCTION,
            "ef_search": neighbours.HNSW_EF_SEARCH,
        },
    }
    if args.alternatives:
        for nprobe in (4, 16):
            found, build, search = ivf_neighbours(x, queries, nprobe)
            row[f"ivf_nprobe{nprobe}"] = {
                "seconds": build + search,
                "recall_at_2": recall(found, truth),
            }
        kd_eps = cKDTree(x.astype(np.float64))
        probe = min(n, 5_000)
        _, seconds = timed(lambda: kd_eps.query(x[:probe].astype(np.float64), k=3, eps=0.5))
        hits = kd_eps.query(x[queries].astype(np.float64), k=3, eps=0.5)[1]
        found = np.stack([[j for j in r if j != q][:2] for q, r in zip(queries, hits, strict=True)])
        row["kdtree_eps_0.5"] = {
            "seconds_estimated": seconds * n / probe,
            "recall_at_2": recall(found, truth),
        }
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="15000,30000,60000,200000,1000000")
    parser.add_argument("--work", type=Path, default=Path("/work/data/realistic"))
    parser.add_argument("--policy-steps", type=int, default=60_000)
    parser.add_argument("--queries", type=int, default=2_000)
    parser.add_argument("--exact-max", type=int, default=60_000, help="largest exact k-d tree")
    parser.add_argument(
        "--no-alternatives", dest="alternatives", action="store_false", help="HNSW default only"
    )
    args = parser.parse_args()
    faiss.omp_set_num_threads(1)
    sizes = [int(s) for s in args.sizes.split(",")]
    data = policy_rollouts(args.work, TaskSpec("HalfCheetah-v5"), args.policy_steps, max(sizes))
    states = prepare(data, index=False).obs
    report: dict[str, Any] = {
        "data": f"HalfCheetah-v5: {args.policy_steps} SAC steps, then noisy rollouts",
        "threads": 1,
        "principal_components": principal_components(states, (0.9, 0.95, 0.99)),
        "sizes": [],
    }
    for n in sizes:
        report["sizes"].append(one_size(np.ascontiguousarray(states[:n]), args))
        print(json.dumps(report["sizes"][-1]), flush=True, file=sys.stderr)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
