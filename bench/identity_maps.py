"""Which identity should compete with ReBA's map on a twin? Eq. 5.12 and returns of two.

Between two runs of one task (a knowledge-base entry and a target's sampling period) there are
two identities a candidate map could be (``workers.core.similarity.references``):

- ``identity_env``: ``x = norm_X(denorm_Y(y))``, the task's own coordinates, the map through
  which the source policy acts exactly as on its own task;
- ``identity``: ``x = y`` in each side's normalised units, i.e. every variable mapped to itself
  with the target's data range stretched onto the source's (MuJoCo state spaces are unbounded,
  so their bounds are the data's).

For each twin and target seed this measures each map's Eq. 5.12 (the same target data and
models as a SimKnoT step: the budget's first ``sampling_steps`` SAC steps, its target model),
beside the collapse reference, and the return of the source policy acting through it on the
target env (deterministic episodes), beside a uniform-random policy and a constant action.

``python -m bench.identity_maps --twin hopper=runs/identity/kb-hopper --seeds 0,1,2``
(repeatable ``--twin LABEL=KB``; the knowledge base's entry of the label's task is the source).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bench.fig56 import FAMILIES, TASKS
from bench.twin_alignment import episode_returns, task_action_box
from workers.core.envs.bounds import Bounds
from workers.core.knowledge import KnowledgeBase, prepare
from workers.core.run_info import run_metadata
from workers.core.sac import SACTrainer
from workers.core.similarity.dynamics import dynamics_similarity
from workers.core.similarity.references import ConstantMap, EnvIdentityMap, IdentityMap
from workers.core.transfer import budget_for
from workers.core.transfer.mapping import TransferredPolicy
from workers.core.transfer.pairwise import train_target_models


def measure(label: str, kb: Path, seed: int, budget: str, episodes: int) -> dict[str, Any]:
    """Both identities' Eq. 5.12 and returns for one twin and target seed."""
    task = TASKS[label]
    entry = next(e for e in KnowledgeBase(kb).entries() if e.meta["task"]["env_id"] == task.env_id)
    plan = budget_for(budget, FAMILIES[label])
    trainer = SACTrainer(task, [seed], plan.sac_config())
    started = time.perf_counter()
    trainer.train(plan.sampling_steps)
    dataset = trainer.dataset(0).head(plan.sampling_steps)
    trainer.close()
    target = prepare(dataset, index=False)
    models = train_target_models(target, plan.model_config(), seed)
    source = entry.prepared(neighbours=False)
    source_models = entry.source_models()
    sb, tb = entry.bounds(), target.bounds

    maps: dict[str, tuple[Any, Any]] = {
        "collapse": (ConstantMap(source.obs.mean(0)), ConstantMap(source.actions.mean(0))),
        "identity": (IdentityMap(), IdentityMap()),
        "identity_env": (EnvIdentityMap(sb.obs, tb.obs), EnvIdentityMap(sb.actions, tb.actions)),
    }
    scores = {
        name: dynamics_similarity(
            target, s, a, source_models, models, plan.similarity_actions, seed
        ).score
        for name, (s, a) in maps.items()
    }
    policy = entry.policy()
    low, high = task_action_box(policy)
    rng = np.random.default_rng(seed)
    returns = {
        name: float(np.mean(episode_returns(
            task, TransferredPolicy(policy, s, a, sb, tb), episodes, 10_000 + seed
        )))
        for name, (s, a) in maps.items() if name != "collapse"
    }  # fmt: skip
    returns["random"] = float(np.mean(episode_returns(
        task, lambda o: rng.uniform(low, high, (len(o), len(low))), episodes, 10_000 + seed
    )))  # fmt: skip
    centre = ((low + high) / 2).astype(np.float32)
    returns["constant"] = float(np.mean(episode_returns(
        task, lambda o: np.tile(centre, (len(o), 1)), episodes, 10_000 + seed
    )))  # fmt: skip
    return {
        "twin": label,
        "seed": seed,
        "rows": len(target),
        "scores": scores,
        "returns": returns,
        "out_of_source_range": out_of_range(sb.obs, tb.obs),
        "seconds": time.perf_counter() - started,
    }


def out_of_range(source: Bounds, target: Bounds) -> float:
    """Mean share of the target's data range per variable that lies outside the source's."""
    width = np.maximum(target.high - target.low, 1e-12)
    outside = np.maximum(source.low - target.low, 0) + np.maximum(target.high - source.high, 0)
    return float(np.mean(np.minimum(outside / width, 1.0)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--twin", action="append", required=True, help="LABEL=KB_FOLDER")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--budget", default="cpu")
    parser.add_argument("--episodes", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    results = []
    for twin in args.twin:
        label, kb = twin.split("=", 1)
        for seed in (int(s) for s in args.seeds.split(",")):
            results.append(measure(label, Path(kb), seed, args.budget, args.episodes))
            print(json.dumps(results[-1]), file=sys.stderr)
    print(json.dumps({"meta": run_metadata(argv=sys.argv), "results": results}, indent=1))


if __name__ == "__main__":
    main()
