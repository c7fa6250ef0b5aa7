"""Benchmark: Chapter 4's value-based similarity at the seed's Table 4.1 sizes.

Random Q tables shaped like FL 16×4, F8 64×4, TA 500×6, AC 6400×3, MC 400×3 and PE 640×20
(uniform values, with 10% of the states left all 0 as unvisited ones). Times
``value_similarity`` (clustering of both tables included) for all 36 source → target pairs
with the batched clustering and, on pairs whose two tables together have at most
``--sklearn-max-rows`` rows, the scikit-learn reference (one ``KMeans`` fit per row); checks
that the two give the same scores and maps. Also times ``label_histograms`` per table and
``transfer_q_values`` per pair. scikit-learn runs under
``threadpoolctl.threadpool_limits(--sklearn-threads)``: on a shared machine its OpenMP threads
only contend over such tiny fits (with the default thread count timings varied tenfold).

Prints one JSON document. ``python bench/value_similarity.py [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import json
import time
from contextlib import AbstractContextManager, nullcontext
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from workers.core.similarity.values import (
    Method,
    ValueSimilarity,
    label_histograms,
    value_similarity,
)
from workers.core.transfer.qvalues import transfer_q_values

TABLE_4_1 = {
    "FL": (16, 4),
    "F8": (64, 4),
    "TA": (500, 6),
    "AC": (6400, 3),
    "MC": (400, 3),
    "PE": (640, 20),
}


def random_table(shape: tuple[int, int], seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    table = rng.random(shape)
    table[rng.random(shape[0]) < 0.1] = 0.0  # unvisited states
    return table


def best_time(fn: Any, repeats: int) -> tuple[Any, float]:
    best, value = float("inf"), None
    for _ in range(repeats):
        started = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - started)
    return value, best


def same(a: ValueSimilarity, b: ValueSimilarity) -> bool:
    return (
        a.state_score == b.state_score
        and a.action_score == b.action_score
        and np.array_equal(a.source_state_for, b.source_state_for)
        and np.array_equal(a.source_action_for, b.source_action_for)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="best of this many (batched)")
    parser.add_argument("--sklearn-max-rows", type=int, default=100_000)
    parser.add_argument("--sklearn-threads", type=int, default=1, help="threadpoolctl limit")
    parser.add_argument("--k", type=int, default=3)
    args = parser.parse_args()
    print(json.dumps(run(args), indent=2))


def limits(method: Method, threads: int) -> AbstractContextManager[Any]:
    """Pin scikit-learn's OpenMP/BLAS threads while it runs; leave the batched path alone."""
    return threadpool_limits(threads) if method == "sklearn" else nullcontext()


def run(args: argparse.Namespace) -> dict[str, Any]:
    tables = {name: random_table(shape, i) for i, (name, shape) in enumerate(TABLE_4_1.items())}
    report: dict[str, Any] = {
        "k": args.k,
        "repeats": args.repeats,
        "sklearn_threads": args.sklearn_threads,
        "tables": TABLE_4_1,
    }

    histograms: dict[str, dict[str, float]] = {}
    for name, table in tables.items():
        histograms[name] = {}
        for method in ("batched", "sklearn"):
            repeats = args.repeats if method == "batched" else 1
            with limits(method, args.sklearn_threads):
                _, seconds = best_time(
                    lambda t=table, m=method: label_histograms(t, args.k, m), repeats
                )
            histograms[name][f"{method}_seconds"] = round(seconds, 5)
    report["label_histograms"] = histograms

    pairs: list[dict[str, Any]] = []
    for source_name, source in tables.items():
        for target_name, target in tables.items():
            row: dict[str, Any] = {"source": source_name, "target": target_name}
            methods: tuple[Method, ...] = ("batched",)
            if len(source) + len(source.T) + len(target) + len(target.T) <= args.sklearn_max_rows:
                methods = ("batched", "sklearn")
            results = {}
            for method in methods:
                repeats = args.repeats if method == "batched" else 1
                with limits(method, args.sklearn_threads):
                    results[method], seconds = best_time(
                        lambda s=source, t=target, m=method: value_similarity(s, t, args.k, m),
                        repeats,
                    )
                row[f"{method}_seconds"] = round(seconds, 5)
            batched = results["batched"]
            row["state_score"] = round(batched.state_score, 4)
            row["action_score"] = round(batched.action_score, 4)
            if "sklearn" in results:
                row["methods_agree"] = same(batched, results["sklearn"])
            _, row["transfer_seconds"] = best_time(
                lambda s=source, r=batched: transfer_q_values(s, r), args.repeats
            )
            row["transfer_seconds"] = round(row["transfer_seconds"], 6)
            pairs.append(row)
    report["pairs"] = pairs

    batched_times = [p["batched_seconds"] for p in pairs]
    sklearn_times = [p["sklearn_seconds"] for p in pairs if "sklearn_seconds" in p]
    report["summary"] = {
        "pairs": len(pairs),
        "batched_total_seconds": round(sum(batched_times), 4),
        "batched_max_seconds": max(batched_times),
        "sklearn_pairs": len(sklearn_times),
        "sklearn_total_seconds": round(sum(sklearn_times), 3),
        "sklearn_max_seconds": max(sklearn_times, default=None),
        "methods_agree_on_all": all(p.get("methods_agree", True) for p in pairs),
        "ac_ac_batched_seconds": next(
            p["batched_seconds"] for p in pairs if p["source"] == p["target"] == "AC"
        ),
    }
    report["goals"] = {
        "every_pair_under_1s_batched": max(batched_times) < 1.0,
        "ac_ac_under_0.25s_batched": report["summary"]["ac_ac_batched_seconds"] < 0.25,
    }
    return report


if __name__ == "__main__":
    main()
