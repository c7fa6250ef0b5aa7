"""Benchmark: time to interactive of the dashboard's sequence page, in Debian's Chromium.

A fresh ``simknot api`` on SQLite (no worker) gets a finished 6-step sequence written over
the worker API (``bench.support.dashboard_data``): per step a transfer and a scratch run for
each of 2 seeds, ``--points`` points per curve (100,000 by default: 2.4M points in all).
Then, for each of ``--rounds`` rounds, the API is restarted (its curve cache empty) and the
sequence page is loaded once cold and ``--warm`` times more. Two of the page's own
``performance.mark`` s, from the navigation's start:

* ``interactive_ms``: the timeline of steps and the similarity heatmap are drawn and every
  control works (the curves load behind them, not blocking anything);
* ``curves_drawn_ms``: the selected step's learning curves (both seed bands) are drawn too,
  i.e. every request the page makes has been answered and drawn.

Prints one JSON document::

    python bench/dashboard.py --out bench/results/dashboard/dashboard.json
    python bench/dashboard.py --points 1000000 --steps 1   # one step, 1M points per curve
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.support.browser import chromium, sign_in
from bench.support.dashboard_data import write_sequence
from simknot.local import LocalSystem


def log(message: str) -> None:
    """Progress on stderr."""
    print(f"[dashboard] {message}", file=sys.stderr, flush=True)


def _load(page: Any, url: str) -> dict[str, float]:
    page.goto(url)
    page.wait_for_selector("[data-testid=learning-curve][data-ready=true]", timeout=60_000)
    marks = page.evaluate(
        """() => Object.fromEntries(['simknot:steps-drawn', 'simknot:curves-drawn'].map(
            n => [n, performance.getEntriesByName(n)[0].startTime]))"""
    )
    curves = page.evaluate(
        """() => performance.getEntriesByType('resource')
            .filter(e => e.name.includes('/api/v1/curves')).map(e => e.duration)"""
    )
    return {
        "interactive_ms": marks["simknot:steps-drawn"],
        "curves_drawn_ms": marks["simknot:curves-drawn"],
        "slowest_curve_request_ms": max(curves) if curves else 0.0,
    }


def _summary(samples: list[dict[str, float]]) -> dict[str, Any]:
    out: dict[str, Any] = {"n": len(samples)}
    for key in samples[0]:
        values = [s[key] for s in samples]
        out[key] = {"median": round(statistics.median(values), 1), "max": round(max(values), 1)}
    return out


def main() -> None:
    """Write the data, load the page, print the timings."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=100_000, help="points per curve")
    parser.add_argument("--steps", type=int, default=6, help="steps of the sequence (≤ 6)")
    parser.add_argument("--rounds", type=int, default=3, help="API restarts (cold loads)")
    parser.add_argument("--warm", type=int, default=5, help="loads after each cold one")
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="simknot-dashboard-") as tmp:
        data_dir = Path(tmp) / "data"
        data_dir.mkdir()
        env = {k: v for k, v in os.environ.items() if not k.startswith("SIMKNOT_")}
        env |= {"SIMKNOT_DATA_DIR": str(data_dir), "SIMKNOT_RUN_REAPER": "false"}
        system = LocalSystem(data_dir, env)
        system.start_api()
        token = (data_dir / "api-token").read_text().strip()
        worker_token = (data_dir / "worker-token").read_text().strip()
        headers = {"Authorization": f"Bearer {token}"}
        user = httpx.Client(base_url=system.url, headers=headers, timeout=600)
        worker = httpx.Client(
            base_url=system.url, headers={"Authorization": f"Bearer {worker_token}"}, timeout=600
        )
        started = time.monotonic()
        n_points = 2 * 2 * args.steps * args.points
        log(f"writing {args.steps} steps, {n_points:,} points")
        written = write_sequence(user, worker, n_steps=args.steps, points=args.points)
        write_seconds = time.monotonic() - started
        cold: list[dict[str, float]] = []
        warm: list[dict[str, float]] = []
        url = f"{system.url}/ui/sequences/{written.sequence_id}"
        try:
            with chromium() as browser:
                for round_ in range(args.rounds):
                    system.stop()
                    system.start_api()
                    context = browser.new_context(viewport={"width": 1400, "height": 1000})
                    page = context.new_page()
                    sign_in(page, system.url, token, "/ui/sequences")
                    cold.append(_load(page, url))
                    for _ in range(args.warm):
                        warm.append(_load(page, url))
                    log(f"round {round_ + 1}: cold {cold[-1]}, warm {warm[-1]}")
                    context.close()
        finally:
            system.stop()
    result = {
        "benchmark": "dashboard time to interactive (sequence page)",
        "steps": args.steps,
        "seeds": 2,
        "points_per_curve": args.points,
        "points_stored": n_points,
        "write_seconds": round(write_seconds, 1),
        "cold": _summary(cold),
        "warm": _summary(warm),
        "goal_ms": 1000,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
        "command": " ".join(["python", *sys.argv]),
    }
    text = json.dumps(result, indent=2)
    if args.out:
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
