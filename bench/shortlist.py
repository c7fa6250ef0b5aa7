"""Benchmark: a step's similarity phase against knowledge bases of 5 and of 50 entries.

Entries are real MuJoCo data (``bench/support/realistic_data.py``, ``policy_rollouts``): 10,000-row
slices of the HalfCheetah-v5 data (a 60k-step SAC run, then noisy rollouts of its policy)
and of the Hopper-v5 data, consolidated as ``KnowledgeBase.add`` does (neighbour indices,
source models at ``--model-epochs``; what consolidation costs is not timed). The target is
another Hopper-v5 slice, prepared with its reward model fitted once.

Timed: what ``run_transfer`` does between the sampling period and the transfer period for
one seed at the ``cpu`` budget: screening (when the KB is larger than ``shortlist``), then
ReBA + Eq. 5.12 + references for every kept entry. Against 50 entries without a shortlist
the time is extrapolated from the mean alignment time (it would take 50 alignments).

``python -m bench.shortlist [--entries 5,50] [--work DIR]``; prints JSON.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import torch

from bench.support.realistic_data import policy_rollouts
from workers.core.dataset import Dataset
from workers.core.envs import TaskSpec, probe_task
from workers.core.knowledge import KnowledgeBase, prepare
from workers.core.models import ModelConfig
from workers.core.sac.policy import GaussianPolicy, PolicyConfig
from workers.core.transfer import budget_for
from workers.core.transfer.pairwise import PairInputs, align_and_score, train_target_models
from workers.core.transfer.shortlist import screen

SLICE = 10_000
CHEETAH, HOPPER = TaskSpec("HalfCheetah-v5"), TaskSpec("Hopper-v5")


def data_slice(data: Dataset, task: TaskSpec, index: int) -> Dataset:
    """Rows ``[index · SLICE, (index + 1) · SLICE)`` with the task's bounds."""
    rows = slice(index * SLICE, (index + 1) * SLICE)
    info = probe_task(task)
    part = Dataset(
        data.obs[rows], data.actions[rows], data.rewards[rows], data.next_obs[rows],
        data.terminated[rows], data.truncated[rows],
    )  # fmt: skip
    return part.with_bounds(info.observation, info.action)


def build_kb(directory: Path, n: int, cheetah: Dataset, hopper: Dataset, epochs: int) -> Any:
    """``n`` entries: Hopper slices 1-4 first, then HalfCheetah slices."""
    kb = KnowledgeBase(directory)
    if len(kb.entries()) == n:
        return kb
    sources = [(HOPPER, hopper, i) for i in range(1, 5)]
    sources += [(CHEETAH, cheetah, i) for i in range(n - len(sources))]
    for task, data, index in sources[:n]:
        part = data_slice(data, task, index)
        info = probe_task(task)
        policy = GaussianPolicy(PolicyConfig(
            info.observation.dim, info.action.dim, (64, 64),
            tuple(info.action.low or ()), tuple(info.action.high or ()),
        ))  # fmt: skip
        kb.add(part, policy, task, info, None, ModelConfig(epochs=epochs), extra={"slice": index})
    return kb


def similarity_phase(kb: Any, target: Any, target_models: Any, shortlist: int) -> dict[str, Any]:
    """Screening plus every kept entry's alignment and score, timed."""
    budget = budget_for({"profile": "cpu", "shortlist": shortlist}, "HopperEnv")
    entries = kb.entries()
    started = time.perf_counter()
    kept = entries
    screening_seconds = 0.0
    if 0 < shortlist < len(entries):
        screening = screen(
            entries, [target], [target_models], [0], shortlist, budget.reba_config(),
            budget.similarity_actions,
        )  # fmt: skip
        screening_seconds = time.perf_counter() - started
        kept = [e for e in entries if e.id in screening.kept]
    alignments = []
    for entry in kept:
        begun = time.perf_counter()
        inputs = PairInputs(
            entry.prepared(), entry.source_models(), target, target_models,
            budget.similarity_actions, 0,
        )  # fmt: skip
        pair = align_and_score(entry.id, inputs, budget.reba_config())
        alignments.append({"entry": entry.id, "seconds": time.perf_counter() - begun,
                           "score": pair.similarity.score})  # fmt: skip
    elapsed = time.perf_counter() - started
    ranked = screen(
        entries, [target], [target_models], [0], len(entries), budget.reba_config(),
        budget.similarity_actions,
    )  # fmt: skip
    best = max(alignments, key=lambda a: a["score"])["entry"]
    return {
        "entries": len(entries),
        "aligned": len(kept),
        # Where the best aligned entry sits in the screening order (1 = first): for a KB
        # aligned whole, what a shortlist of k would have kept.
        "best_aligned_screening_rank": ranked.kept.index(best) + 1,
        "screening_seconds": screening_seconds,
        "seconds": elapsed,
        "alignments": alignments,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--entries", default="5,50")
    parser.add_argument("--shortlist", type=int, default=5)
    parser.add_argument("--model-epochs", type=int, default=5)
    parser.add_argument("--work", type=Path, default=Path("/work/data/realistic"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    cheetah = policy_rollouts(args.work, CHEETAH, 60_000, 1_000_000)
    hopper = policy_rollouts(args.work, HOPPER, 20_000, 50_000)
    target = prepare(data_slice(hopper, HOPPER, 0))
    target_models = train_target_models(target, budget_for("cpu", "HopperEnv").model_config())
    report: dict[str, Any] = {"shortlist": args.shortlist, "slice_rows": SLICE, "runs": []}
    for n in (int(v) for v in args.entries.split(",")):
        kb = build_kb(args.work / f"shortlist-kb-{n}", n, cheetah, hopper, args.model_epochs)
        report["runs"].append(similarity_phase(kb, target, target_models, args.shortlist))
    small, large = report["runs"][0], report["runs"][-1]
    per_alignment = large["seconds"] - large["screening_seconds"]
    report["ratio_large_to_small"] = large["seconds"] / small["seconds"]
    report["without_shortlist_seconds_extrapolated"] = (
        large["entries"] * per_alignment / max(large["aligned"], 1)
    )
    report["goal_at_most_2x"] = report["ratio_large_to_small"] <= 2.0
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
