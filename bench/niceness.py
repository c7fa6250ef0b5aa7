"""Does this machine honour niceness? A sequence's critical path beside its niced helpers.

A lifelong sequence runs its step in a process at nice 0, and beside it the next step's
sampling phase (nice +10) and the baseline lane (nice +19), which should only take the time
the step leaves free. This measures that premise with one fixed piece of the step's work
(SAC on ``--env``, 3 stacked seeds, ``--steps`` env steps, no evaluations), each run in a fresh
process:

- ``alone``: the work by itself;
- ``beside_equal``: two copies at nice 0 (two cores: each should take as long as alone);
- ``beside_niced``: one copy at nice 0 beside copies at nice +10 and +19, the sequence's
  shape (three processes on two cores: the nice-0 copy should still take as long as alone,
  the +19 copy longest).

Prints one JSON document: the seconds of every copy and each nice-0 copy's slowdown against
``alone`` (1.0: niceness honoured). ``python -m bench.niceness --steps 4000``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from workers.core.run_info import package_versions

ROOT = Path(__file__).resolve().parents[1]


def run_copies(niceness: list[int], env_id: str, steps: int) -> list[float]:
    """Start one copy of the work per niceness at once; each copy's seconds, in that order."""
    command = [sys.executable, "-m", "bench.niceness", "--one", "--env", env_id]
    children = [
        subprocess.Popen(
            ["nice", "-n", str(n), *command, "--steps", str(steps)],
            stdout=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        for n in niceness
    ]
    outputs = [child.communicate()[0] for child in children]
    if any(child.returncode for child in children):
        raise SystemExit("a copy failed")
    return [float(out.strip().splitlines()[-1]) for out in outputs]


def one_copy(env_id: str, steps: int) -> float:
    """The work itself, in this process: its seconds."""
    import torch

    from bench.stacking import train_stack

    torch.set_num_threads(1)
    return float(train_stack(env_id, 3, steps, min(500, steps // 2))["seconds"])


def measure(env_id: str, steps: int, repeats: int) -> dict[str, Any]:
    """Every arrangement ``repeats`` times, interleaved (so drift spreads over all of them)."""
    shapes = {"alone": [0], "beside_equal": [0, 0], "beside_niced": [0, 10, 19]}
    seconds: dict[str, list[list[float]]] = {name: [] for name in shapes}
    started = time.perf_counter()
    for _ in range(repeats):
        for name, niceness in shapes.items():
            seconds[name].append(run_copies(niceness, env_id, steps))
    alone = sum(r[0] for r in seconds["alone"]) / repeats
    slowdown = {
        name: [round(r[0] / alone, 3) for r in runs]
        for name, runs in seconds.items()
        if name != "alone"
    }
    return {
        "env": env_id,
        "steps": steps,
        "repeats": repeats,
        "cpus": os.cpu_count(),
        "niceness": {name: niceness for name, niceness in shapes.items()},
        "seconds": seconds,
        "alone_mean_s": round(alone, 3),
        "nice0_slowdown": slowdown,
        "wall_s": round(time.perf_counter() - started, 1),
        "versions": package_versions(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Walker2d-v5")
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(one_copy(args.env, args.steps))
        return
    print(json.dumps(measure(args.env, args.steps, args.repeats), indent=2))


if __name__ == "__main__":
    main()
