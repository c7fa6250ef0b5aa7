"""Benchmark: tabular Q-learning (``learn_from_scratch``) on the six tasks of Table 4.1.

FrozenLake-v1 (4x4, slippery), FrozenLake-v1 8x8, Taxi-v4, and Acrobot-v1, MountainCar-v0 and
Pendulum-v1 discretised with the ``"seed"`` grids, one seed each, the seed's schedules and
evaluation (10 greedy episodes every 100, Section 4.3.1), in the compiled kernels. For
comparison, the generic loop over the Gymnasium env (the same algorithm, one ``env.step`` per
step) learns FrozenLake-v1 for fewer episodes; ``speedup`` is the ratio of env steps per
second.

Reported per task: wall seconds of the whole run (evaluations included), training episodes per
second, training env steps per second (evaluation steps are not counted, so these rates are
lower bounds), and the last greedy return as a sanity check. The kernels are compiled (or
loaded from numba's on-disk cache) once before anything is timed (``compile_seconds``). One
process, one core: the kernels are single-threaded.

Prints one JSON document; ``--out`` writes it to a file too::

    python bench/qlearning.py                            # 300,000 / 30,000 episodes
    python bench/qlearning.py --episodes 1000            # every task 1,000 episodes
    python bench/qlearning.py --out bench/results/qlearning/qlearning.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any
from unittest import mock

import numba
import numpy as np

from workers.core.envs import TaskSpec
from workers.core.tabular.qlearning import QLearningConfig, learn_from_scratch

TOY_TEXT = {
    "FrozenLake-v1": TaskSpec("FrozenLake-v1"),
    "FrozenLake-v1 8x8": TaskSpec("FrozenLake-v1", {"map_name": "8x8"}),
    "Taxi-v4": TaskSpec("Taxi-v4"),
}
CONTROL = {
    "Acrobot-v1": TaskSpec("Acrobot-v1", discretize="seed"),
    "MountainCar-v0": TaskSpec("MountainCar-v0", discretize="seed"),
    "Pendulum-v1": TaskSpec("Pendulum-v1", discretize="seed"),
}


def measure(task: TaskSpec, episodes: int, seed: int, generic: bool = False) -> dict[str, Any]:
    """One ``learn_from_scratch`` run, timed."""
    config = QLearningConfig(episodes=episodes)
    started = time.perf_counter()
    if generic:  # no kernel model: the Gymnasium loop
        with mock.patch("workers.core.tabular.qlearning.tabular_model", return_value=None):
            result = learn_from_scratch(task, [seed], config)
    else:
        result = learn_from_scratch(task, [seed], config)
    seconds = time.perf_counter() - started
    steps = int(result.env_steps[0])
    return {
        "loop": "gymnasium" if generic else "kernel",
        "episodes": episodes,
        "seconds": round(seconds, 3),
        "episodes_per_second": round(episodes / seconds, 1),
        "env_steps": steps,
        "env_steps_per_second": round(steps / seconds, 1),
        "evaluations": int(result.curve.shape[1]),
        "final_greedy_return": round(float(result.curve[0, -1]), 3),
        "last_10_evaluations_mean": round(float(np.mean(result.curve[0, -10:])), 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--episodes", type=int, default=None, help="episodes of every task (overrides the next two)"
    )
    parser.add_argument("--toy-episodes", type=int, default=300_000, help="toy-text tasks")
    parser.add_argument("--control-episodes", type=int, default=30_000, help="control tasks")
    parser.add_argument("--generic-episodes", type=int, default=2000, help="Gymnasium loop")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = parser.parse_args()
    toy = args.episodes or args.toy_episodes
    control = args.episodes or args.control_episodes

    load = os.getloadavg()
    started = time.perf_counter()
    learn_from_scratch(TOY_TEXT["FrozenLake-v1"], [0], QLearningConfig(episodes=1))
    compile_seconds = time.perf_counter() - started

    tasks: dict[str, Any] = {}
    for name, task in TOY_TEXT.items():
        tasks[name] = measure(task, toy, args.seed)
    for name, task in CONTROL.items():
        tasks[name] = measure(task, control, args.seed)
    generic = measure(TOY_TEXT["FrozenLake-v1"], args.generic_episodes, args.seed, generic=True)
    kernel = tasks["FrozenLake-v1"]
    report = {
        "seed": args.seed,
        "numba": numba.__version__,
        "python": platform.python_version(),
        "cpu": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "load_average_at_start": [round(v, 2) for v in load],
        "compile_seconds": round(compile_seconds, 3),
        "tasks": tasks,
        "generic_frozen_lake": {
            **generic,
            "speedup_env_steps_per_second": round(
                kernel["env_steps_per_second"] / generic["env_steps_per_second"], 1
            ),
        },
        "total_seconds": round(time.perf_counter() - started, 1),
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
