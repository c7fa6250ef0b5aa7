"""The forgetting phase of a lifelong run: every step re-evaluating every entry, or each once.

After each step the lifelong loop re-evaluates every entry's policy on its own task (SPEC §1).
The entries are frozen and the episodes' seeds fixed, so a run's ``ForgettingMemo`` evaluates
each entry once and reuses its return afterwards. This measures both on one knowledge base:
one entry per task of ``--tasks`` (a SAC policy trained ``--steps`` env steps, one seed, so the
episodes last as long as a learning policy's do) or a run's ``--knowledge-base`` (its entries
in the order they were stored), then the forgetting phase of steps
1..T of a run over those tasks, once evaluating everything (the code before the memo) and
once with the memo:

- ``steps``: per step, the seconds of each way and whether their records are equal;
- ``evaluations``: how many policies each way evaluated, T (T + 1) / 2 against T;
- ``seconds``: the phase's total each way, and the memo's share of the reference.

``python -m bench.forgetting --steps 3000``
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import torch

from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase, KnowledgeEntry
from workers.core.knowledge.forgetting import ForgettingMemo, check_forgetting
from workers.core.models import ModelConfig
from workers.core.run_info import package_versions
from workers.core.sac import SACConfig, SACTrainer

SEQUENCE_A = ",".join((
    "Swimmer-v5", "InvertedDoublePendulum-v5", "Walker2d-v5", "Hopper-v5",
    "InvertedPendulum-v5:dense", "HalfCheetah-v5",
))  # fmt: skip
"""The tasks of Table 6.2's sequence A, in its order."""


def parse_task(text: str) -> TaskSpec:
    """``ENV_ID`` or ``ENV_ID:REWARD`` (``InvertedPendulum-v5:dense``)."""
    env_id, _, reward = text.partition(":")
    return TaskSpec(env_id, reward=reward) if reward else TaskSpec(env_id)


def task_label(task: TaskSpec) -> str:
    """``ENV_ID`` or ``ENV_ID:REWARD``, as ``--tasks`` takes it."""
    return task.env_id + ("" if task.reward == "default" else f":{task.reward}")


def trained_entry(kb: KnowledgeBase, task: TaskSpec, steps: int) -> KnowledgeEntry:
    """An entry of ``task``: seed 0's policy after ``steps`` SAC steps, and its data."""
    trainer = SACTrainer(task, [0], SACConfig(eval_every=0, learning_starts=min(1000, steps // 2)))
    try:
        trainer.train(steps)
        return kb.add(
            trainer.dataset(0), trainer.policy(0), task, trainer.env_info, None,
            ModelConfig(epochs=1),
        )  # fmt: skip
    finally:
        trainer.close()


def timed(entries: list[KnowledgeEntry], episodes: int, memo: ForgettingMemo | None) -> Any:
    """The records of one step's forgetting phase and its seconds."""
    start = time.perf_counter()
    records = check_forgetting(entries, episodes, seed=0, memo=memo)
    return records, time.perf_counter() - start


def compare(tasks: list[TaskSpec], steps: int, episodes: int) -> dict[str, Any]:
    """The report (see the module docstring) on entries trained here, one per task."""
    with tempfile.TemporaryDirectory() as folder:
        kb = KnowledgeBase(folder)
        report = compare_entries([trained_entry(kb, task, steps) for task in tasks], episodes)
    return {**report, "sac_steps": steps}


def compare_entries(entries: list[KnowledgeEntry], episodes: int) -> dict[str, Any]:
    """The report on ``entries``, consolidated in this order (a run's knowledge base)."""
    tasks = [TaskSpec.from_dict(entry.meta["task"]) for entry in entries]
    memo, rows = ForgettingMemo(), []
    every_total = memo_total = 0.0
    for t in range(1, len(entries) + 1):
        everything, every_s = timed(entries[:t], episodes, None)
        once, memo_s = timed(entries[:t], episodes, memo)
        every_total, memo_total = every_total + every_s, memo_total + memo_s
        rows.append({
            "step": t - 1, "task": task_label(tasks[t - 1]), "entries": t,
            "seconds_every_entry": round(every_s, 3), "seconds_memo": round(memo_s, 3),
            "records_equal": once == everything,
        })  # fmt: skip
    n = len(tasks)
    return {
        "tasks": [task_label(task) for task in tasks],
        "episodes": episodes, "threads": torch.get_num_threads(),
        "steps": rows,
        "evaluations": {
            "every_entry": n * (n + 1) // 2, "memo": memo.evaluated, "memo_reused": memo.reused,
        },
        "seconds": {
            "every_entry": round(every_total, 3), "memo": round(memo_total, 3),
            "memo_share": round(memo_total / every_total, 3),
            "saved": round(every_total - memo_total, 3),
        },
        "all_records_equal": all(row["records_equal"] for row in rows),
        "versions": package_versions(("torch", "numpy", "gymnasium", "mujoco")),
    }  # fmt: skip


def main() -> None:
    """Parse the arguments, measure, print the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=SEQUENCE_A, help="comma-separated ENV_ID[:REWARD]")
    parser.add_argument("--steps", type=int, default=3000, help="SAC steps per entry's policy")
    parser.add_argument("--episodes", type=int, default=5, help="the `cpu` budget's eval episodes")
    parser.add_argument(
        "--knowledge-base", type=Path, default=None,
        help="a run's knowledge base (e.g. RUN/kb): its entries instead of training --tasks",
    )  # fmt: skip
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.knowledge_base is not None:
        entries = KnowledgeBase(args.knowledge_base).entries("continuous")
        if not entries:
            parser.error(f"--knowledge-base {args.knowledge_base}: no continuous entries")
        report = compare_entries(entries, args.episodes)
    else:
        tasks = [parse_task(text) for text in args.tasks.split(",")]
        report = compare(tasks, args.steps, args.episodes)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
