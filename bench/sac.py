"""Benchmark: SimKnoT's SAC against Stable-Baselines3's SAC at the same settings.

Speed (``--part speed``): env steps per second of SB3 (1 seed), ours (1 seed) and ours
(5 seeds stacked), on InvertedPendulum-v5 and HalfCheetah-v5. Each measurement runs in a fresh
subprocess (the same start conditions), one after another, with one torch thread, no
evaluation during training; SB3 uses ``net_arch=[64, 64]``, batch 64, lr 1e-3,
``learning_starts=100`` (Table A.3, as ours).

Quality (``--part quality``): 5 seeds of each on InvertedPendulum-v5 (10,000 steps) and
InvertedDoublePendulum-v5 (20,000 steps); the final policies are evaluated identically
(10 deterministic episodes, fixed reset seeds) and compared with Welch's t-test (p = 0.05).

Prints one JSON document on stdout. Usage::

    python bench/sac.py --part speed --steps 3000
    python bench/sac.py --part quality
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from typing import Any

import numpy as np

SPEED_ENVS = ("InvertedPendulum-v5", "HalfCheetah-v5")
QUALITY_RUNS = (("InvertedPendulum-v5", 10_000), ("InvertedDoublePendulum-v5", 20_000))
EVAL_EPISODES = 10
EVAL_SEED_BASE = 10_000


def evaluate(act: Any, env_id: str) -> float:
    """Mean return of ``act(obs) -> action`` over the fixed evaluation episodes."""
    import gymnasium as gym

    env = gym.make(env_id)
    returns = []
    for episode in range(EVAL_EPISODES):
        obs, _ = env.reset(seed=EVAL_SEED_BASE + episode)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns))


def run_sb3(env_id: str, steps: int, seed: int, evaluate_after: bool) -> dict[str, Any]:
    import gymnasium as gym
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(1)
    model = SAC(
        "MlpPolicy",
        gym.make(env_id),
        policy_kwargs={"net_arch": [64, 64]},
        batch_size=64,
        learning_rate=1e-3,
        learning_starts=100,
        buffer_size=max(steps, 1000),
        seed=seed,
        device="cpu",
        verbose=0,
    )
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - start
    result: dict[str, Any] = {"seconds": seconds, "steps_per_second": steps / seconds}
    if evaluate_after:
        result["final_return"] = evaluate(
            lambda obs: model.predict(obs, deterministic=True)[0], env_id
        )
    return result


def run_ours(env_id: str, steps: int, seeds: list[int], evaluate_after: bool) -> dict[str, Any]:
    import torch

    from workers.core.envs import TaskSpec
    from workers.core.sac import SACConfig, SACTrainer

    torch.set_num_threads(1)
    trainer = SACTrainer(TaskSpec(env_id), seeds, SACConfig(eval_every=0, buffer_size=steps))
    segment = trainer.train(steps)
    result: dict[str, Any] = {
        "seconds": segment.seconds,
        "steps_per_second": segment.steps_per_second,
        "seed_steps_per_second": segment.steps_per_second * len(seeds),
    }
    if evaluate_after:
        result["final_returns"] = [
            evaluate(trainer.policy(i).act, env_id) for i in range(len(seeds))
        ]
    return result


def in_subprocess(kind: str, **kwargs: Any) -> dict[str, Any]:
    """Run one measurement in a fresh interpreter and return its JSON."""
    done = subprocess.run(
        [sys.executable, __file__, "--one", json.dumps({"kind": kind, **kwargs})],
        capture_output=True,
        text=True,
        check=True,
    )
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def speed(steps: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for env_id in SPEED_ENVS:
        sb3 = in_subprocess("sb3", env_id=env_id, steps=steps, seed=0, evaluate_after=False)
        one = in_subprocess("ours", env_id=env_id, steps=steps, seeds=[0], evaluate_after=False)
        five = in_subprocess(
            "ours", env_id=env_id, steps=steps, seeds=[0, 1, 2, 3, 4], evaluate_after=False
        )
        out[env_id] = {
            "sb3_steps_per_second": round(sb3["steps_per_second"], 1),
            "ours_1_seed_steps_per_second": round(one["steps_per_second"], 1),
            "ours_5_seeds_seed_steps_per_second": round(five["seed_steps_per_second"], 1),
            "ratio_1_seed": round(one["steps_per_second"] / sb3["steps_per_second"], 2),
            "ratio_5_seeds_aggregate": round(
                five["seed_steps_per_second"] / sb3["steps_per_second"], 2
            ),
        }
    return {"part": "speed", "steps": steps, "results": out}


def quality(seeds: list[int]) -> dict[str, Any]:
    from scipy import stats

    out: dict[str, Any] = {}
    for env_id, steps in QUALITY_RUNS:
        sb3 = [
            in_subprocess("sb3", env_id=env_id, steps=steps, seed=s, evaluate_after=True)[
                "final_return"
            ]
            for s in seeds
        ]
        ours = in_subprocess("ours", env_id=env_id, steps=steps, seeds=seeds, evaluate_after=True)[
            "final_returns"
        ]
        test = stats.ttest_ind(ours, sb3, equal_var=False)
        out[env_id] = {
            "steps": steps,
            "sb3_mean": round(float(np.mean(sb3)), 1),
            "sb3_std": round(float(np.std(sb3)), 1),
            "ours_mean": round(float(np.mean(ours)), 1),
            "ours_std": round(float(np.std(ours)), 1),
            "sb3_returns": [round(r, 1) for r in sb3],
            "ours_returns": [round(r, 1) for r in ours],
            "welch_t": round(float(test.statistic), 3),
            "welch_p": round(float(test.pvalue), 4),
            "ours_significantly_worse": bool(test.pvalue < 0.05 and np.mean(ours) < np.mean(sb3)),
        }
    return {"part": "quality", "seeds": seeds, "eval_episodes": EVAL_EPISODES, "results": out}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", choices=("speed", "quality", "all"), default="speed")
    parser.add_argument("--steps", type=int, default=3000, help="steps per speed measurement")
    parser.add_argument("--seeds", default="0,1,2,3,4", help="seeds of the quality runs")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        spec = json.loads(args.one)
        kind = spec.pop("kind")
        print(json.dumps(run_sb3(**spec) if kind == "sb3" else run_ours(**spec)))
        return
    seeds = [int(s) for s in args.seeds.split(",")]
    report: dict[str, Any] = {"torch_threads": 1}
    if args.part in ("speed", "all"):
        report["speed"] = speed(args.steps)
    if args.part in ("quality", "all"):
        report["quality"] = quality(seeds)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
