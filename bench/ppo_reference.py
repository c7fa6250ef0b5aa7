"""Benchmark: this project's PPO against Stable-Baselines3's PPO, same settings, same protocol.

Both run :class:`~workers.core.ppo.config.PPOConfig`'s defaults (the PPO paper's MuJoCo
settings, SB3's defaults where it is silent) for ``--steps`` env steps per seed on each seed
of ``--seeds``, and are evaluated the same way: every ``--eval-every`` steps, ``--eval-episodes``
episodes with the mean action, on evaluation envs reset with the same seeds. Per seed the
score is the mean return over every evaluation after step 0 (the area under the learning
curve) and the final return (mean of the last 3 evaluations). The verdict is a one-sided
Welch t-test of "ours is worse" on each score (p < 0.05: significantly worse). A uniform-random
policy's return on the same evaluation envs is printed beside them as the trivial reference.

Needs stable-baselines3 (the ``dev`` extra, which ``make install`` installs). Prints one
JSON document:

    python -m bench.ppo_reference --env InvertedPendulum-v5 --steps 100000 --seeds 0,1,2,3,4
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from typing import Any

import numpy as np
import torch
from scipy import stats

from workers.core.envs import TaskSpec, make_env
from workers.core.ppo import PPOConfig, PPOTrainer
from workers.core.run_info import run_metadata
from workers.core.seeding import Stream, derive_seed


def evaluation_returns(
    act: Any, task: TaskSpec | str, seed: int, index: int, episodes: int
) -> float:
    """Mean return of ``act`` (obs -> env action) over ``episodes`` seeded episodes."""
    total = 0.0
    for e in range(episodes):
        env = make_env(task if isinstance(task, TaskSpec) else TaskSpec(task))
        obs, _ = env.reset(seed=derive_seed(seed, Stream.EVALUATION, index, e))
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs))
            total += float(reward)
            done = terminated or truncated
        env.close()
    return total / episodes


def run_ours(env_id: str, seeds: list[int], config: PPOConfig, steps: int) -> dict[str, Any]:
    """Our PPO, every seed stacked in one trainer; its own evaluation protocol."""
    started = time.perf_counter()
    trainer = PPOTrainer(TaskSpec(env_id), seeds, config, keep_data=False)
    trainer.train(steps)
    trainer.close()
    curve = trainer.curve.mean_returns()  # (points, seeds)
    return {
        "steps": trainer.curve.steps,
        "returns": curve.T.tolist(),
        "seconds": time.perf_counter() - started,
    }


def run_sb3(env_id: str, seed: int, config: PPOConfig, steps: int) -> dict[str, Any]:
    """Stable-Baselines3's PPO with the same settings, evaluated as ours is."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    started = time.perf_counter()
    points: list[tuple[int, float]] = []

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % config.eval_every == 0:
                index = len(points)
                points.append((self.num_timesteps, evaluation_returns(
                    lambda o: model.predict(o, deterministic=True)[0], env_id, seed, index,
                    config.eval_episodes,
                )))  # fmt: skip
            return True

    model = PPO(
        "MlpPolicy", gym.make(env_id), learning_rate=config.lr, n_steps=config.n_steps,
        batch_size=config.batch_size, n_epochs=config.n_epochs, gamma=config.gamma,
        gae_lambda=config.gae_lambda, clip_range=config.clip_range, ent_coef=config.ent_coef,
        vf_coef=config.vf_coef, max_grad_norm=config.max_grad_norm, seed=seed, device="cpu",
        policy_kwargs={"net_arch": {"pi": list(config.hidden_sizes),
                                    "vf": list(config.hidden_sizes)},
                       "log_std_init": config.log_std_init},
    )  # fmt: skip
    points.append((0, evaluation_returns(
        lambda o: model.predict(o, deterministic=True)[0], env_id, seed, 0, config.eval_episodes
    )))  # fmt: skip
    model.learn(steps, callback=Evaluate())
    return {
        "steps": [p[0] for p in points],
        "returns": [p[1] for p in points],
        "seconds": time.perf_counter() - started,
    }


def scores(returns: list[float]) -> dict[str, float]:
    """Area under the curve (evaluations after step 0) and the final return (last 3)."""
    after = returns[1:] or returns
    return {"auc": float(np.mean(after)), "final": float(np.mean(returns[-3:]))}


def verdict(ours: list[float], theirs: list[float]) -> dict[str, Any]:
    """Mean ± std of both, and the one-sided Welch test of "ours is worse"."""
    if np.ptp(ours) == 0 and np.ptp(theirs) == 0:  # no spread: the test is undefined
        p_value = 1.0 if np.mean(ours) >= np.mean(theirs) else 0.0
    else:
        p_value = float(stats.ttest_ind(ours, theirs, equal_var=False, alternative="less").pvalue)
    return {
        "ours": [float(np.mean(ours)), float(np.std(ours, ddof=1))],
        "sb3": [float(np.mean(theirs)), float(np.std(theirs, ddof=1))],
        "p_ours_worse": p_value,
        "significantly_worse": bool(p_value < 0.05),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="InvertedPendulum-v5")
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--eval-every", type=int, default=10_000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(1)
    process_run = run_metadata(kind="bench.ppo_reference")  # the code at the start
    seeds = [int(s) for s in args.seeds.split(",")]
    config = replace(PPOConfig(), eval_every=args.eval_every, eval_episodes=args.eval_episodes)
    ours = run_ours(args.env, seeds, config, args.steps)
    sb3 = [run_sb3(args.env, seed, config, args.steps) for seed in seeds]
    random_env = make_env(TaskSpec(args.env))
    space = random_env.action_space
    space.seed(0)
    trivial = [
        evaluation_returns(lambda _: space.sample(), args.env, s, 0, args.eval_episodes)
        for s in seeds
    ]
    our_scores = [scores(r) for r in ours["returns"]]
    sb3_scores = [scores(r["returns"]) for r in sb3]
    report = {
        "env": args.env,
        "steps": args.steps,
        "seeds": seeds,
        "config": config.to_dict(),
        "ours": ours,
        "sb3": sb3,
        "random_policy_return": [float(np.mean(trivial)), float(np.std(trivial, ddof=1))],
        "auc": verdict([s["auc"] for s in our_scores], [s["auc"] for s in sb3_scores]),
        "final": verdict([s["final"] for s in our_scores], [s["final"] for s in sb3_scores]),
        "run": process_run,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
