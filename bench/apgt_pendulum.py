"""Benchmark: does APGT's source advantage help? APGT against its own PPO, on a pendulum.

Sources: SAC on InvertedPendulum-v5 (dense reward) and on InvertedDoublePendulum-v5,
``--source-steps`` each (seed 1000 + i), consolidated with their critics. Target:
InvertedPendulum-v5 (dense), ``--steps`` env steps, seeds ``--seeds``, two runs on the same
seeds: APGT against the two sources, and APGT against an empty knowledge base (plain PPO, its
trivial reference: what the source advantage is measured against). Per seed the area under the
learning curve (evaluations after step 0) and the final return; Welch t-tests both ways; the
sources APGT chose. A uniform-random policy's return on the evaluation episodes is printed too.

Prints one JSON document::

    python -m bench.apgt_pendulum --source-steps 20000 --steps 20000 --seeds 0,1,2,3,4
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy import stats

from workers.core.apgt import APGTResult, run_apgt
from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase
from workers.core.models import ModelConfig
from workers.core.run_info import run_metadata
from workers.core.sac import SACConfig, SACTrainer
from workers.core.transfer import budget_for

SOURCES = (TaskSpec("InvertedPendulum-v5", reward="dense"), TaskSpec("InvertedDoublePendulum-v5"))
TARGET = TaskSpec("InvertedPendulum-v5", reward="dense")


def build_sources(directory: Path, steps: int) -> tuple[KnowledgeBase, list[dict[str, Any]]]:
    """The two SAC sources, consolidated with their critics."""
    kb, made = KnowledgeBase(directory), []
    for i, task in enumerate(SOURCES):
        started = time.perf_counter()
        trainer = SACTrainer(task, [1000 + i], SACConfig(eval_every=steps, eval_episodes=5))
        trainer.train(steps)
        data = trainer.dataset(0)
        final = float(trainer.curve.mean_returns()[-1, 0])
        entry = kb.add(
            data, trainer.policy(0), task, trainer.env_info, final,
            ModelConfig(epochs=50, patience=5, min_updates=2000),
            state_values=trainer.policy_values(0, data.obs),
        )  # fmt: skip
        trainer.close()
        made.append({"entry_id": entry.id, "task": task.to_dict(), "final_return": final,
                     "seconds": time.perf_counter() - started})  # fmt: skip
    return kb, made


def scores(result: APGTResult) -> dict[str, list[float]]:
    """Per seed: area under the curve (evaluations after step 0) and the final return."""
    curves = result.trainer.curve.mean_returns()  # (points, seeds)
    return {"auc": curves[1:].mean(axis=0).tolist(), "final": curves[-1].tolist()}


def compare(apgt: list[float], ppo: list[float]) -> dict[str, Any]:
    """Mean ± std of both and two one-sided Welch tests."""
    better = stats.ttest_ind(apgt, ppo, equal_var=False, alternative="greater").pvalue
    worse = stats.ttest_ind(apgt, ppo, equal_var=False, alternative="less").pvalue
    return {
        "apgt": [float(np.mean(apgt)), float(np.std(apgt, ddof=1))],
        "ppo": [float(np.mean(ppo)), float(np.std(ppo, ddof=1))],
        "p_apgt_better": float(better),
        "p_apgt_worse": float(worse),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source-steps", type=int, default=20_000)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--seeds", default="0,1,2,3,4")
    args = parser.parse_args()
    torch.set_num_threads(1)
    process_run = run_metadata(kind="bench.apgt_pendulum")  # the code at the start
    seeds = [int(s) for s in args.seeds.split(",")]
    # APGT has no sampling or transfer phase: only total_steps and the evaluation cadence count.
    phases = {"sampling_steps": 1, "transfer_steps": 0, "total_steps": args.steps}
    budget = budget_for({"profile": "cpu", **phases}, "InvertedPendulumEnv")
    with tempfile.TemporaryDirectory() as folder:
        kb, sources = build_sources(Path(folder) / "kb", args.source_steps)
        runs: dict[str, APGTResult] = {}
        seconds: dict[str, float] = {}
        for name, entries in (("apgt", kb.entries()), ("ppo", [])):
            started = time.perf_counter()
            runs[name] = run_apgt(TARGET, entries, budget, seeds)
            seconds[name] = time.perf_counter() - started
            runs[name].trainer.close()
    by_run = {name: scores(result) for name, result in runs.items()}
    chosen = Counter(s.chosen for s in runs["apgt"].selections)
    names = {s["entry_id"]: s["task"]["env_id"] + "/" + s["task"]["reward"] for s in sources}
    report = {
        "sources": sources,
        "target": TARGET.to_dict(),
        "steps": args.steps,
        "seeds": seeds,
        "budget": budget.to_dict(),
        "curves": {n: r.trainer.curve.mean_returns().T.tolist() for n, r in runs.items()},
        "steps_evaluated": runs["apgt"].trainer.curve.steps,
        "scores": by_run,
        "auc": compare(by_run["apgt"]["auc"], by_run["ppo"]["auc"]),
        "final": compare(by_run["apgt"]["final"], by_run["ppo"]["final"]),
        "selections_by_source": {names[k]: v for k, v in chosen.items()},
        "last_choice_per_seed": [names[c] if c else None for c in runs["apgt"].chosen()],
        "seconds": seconds,
        "run": process_run,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
