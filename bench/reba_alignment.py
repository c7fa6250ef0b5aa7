"""Does the alignment carry information? ReBA variants on IDP → IDP, real SAC data.

The issue's pass criteria (#12, item 4), measured over seeds: a 20,000-row source run
(seed 1000) against the first 2,000 and 10,000 rows of target runs (seeds 0, 1, 2), with the
``cpu`` budget's ReBA length and models. For each variant, seed and target size it prints
Eq. 5.12's score, its reference scores (collapse / uniform / identity, same models), the
margin over the collapse value, and the states' and actions' diagnostics; then whether each
variant passes.

``python bench/reba_alignment.py --work runs/reba-data > bench/results/reba_alignment.json``
(``--variants`` picks some of ``VARIANTS``, comma-separated; ``--sizes 2000`` one size;
``--candidates '{"gp512": {"geometry_points": 512}}'`` adds variants of the default, with
``min_updates`` overriding the budget's).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.realistic_data import sampling_period, source_and_targets
from workers.core.envs import TaskSpec
from workers.core.knowledge import prepare
from workers.core.knowledge.base import train_source_models
from workers.core.reba.config import ReBAConfig
from workers.core.transfer import align_and_score, budget_for
from workers.core.transfer.pairwise import train_target_models

VARIANTS: dict[str, ReBAConfig] = {
    "seed-literal": ReBAConfig.variant("seed-literal"),
    "he": ReBAConfig.variant("seed-literal", init="he"),
    "he+all-pairs": ReBAConfig.variant("informative", unit_codes=False),
    "informative": ReBAConfig.variant("informative"),
    # Table 5.2's ablation of the default.
    "informative w/o A": ReBAConfig.variant("informative", alignment_loss=False),
    "informative w/o GP": ReBAConfig.variant("informative", geometry_loss=False),
    "informative w/o A and GP": ReBAConfig.variant(
        "informative", alignment_loss=False, geometry_loss=False
    ),
}
MARGIN_GOAL = {2000: 0.05, 10000: 0.02}


def candidate_configs(candidates: dict[str, dict[str, Any]], budget: Any) -> dict[str, ReBAConfig]:
    """Variants of the default: the budget's ReBA with each candidate's changes."""
    configs: dict[str, ReBAConfig] = {}
    for name, changes in candidates.items():
        changes = dict(changes)
        min_updates = changes.pop("min_updates", None)
        if "lambdas" in changes:
            changes["lambdas"] = tuple(changes["lambdas"])
        config = budget.reba_config(ReBAConfig.variant("informative", **changes))
        if min_updates is not None:
            config = dataclasses.replace(config, min_updates=int(min_updates))
        configs[name] = config
    return configs


def passes(result: dict[str, Any], n_rows: int) -> dict[str, bool]:
    """The issue's criteria on one (seed, size) result."""
    checks: dict[str, bool] = {}
    for space in ("states", "actions"):
        d = result["diagnostics"][space]
        checks[f"{space}_code_cosine<0.95"] = d["code_cosine"] < 0.95
        checks[f"{space}_reconstruction<0.7"] = d["reconstruction_ratio"] < 0.7
        checks[f"{space}_spread_in_[0.5,1.5]"] = 0.5 <= d["mapped_spread"] <= 1.5
    checks[f"margin>={MARGIN_GOAL.get(n_rows, 0.02)}"] = result["margin"] >= MARGIN_GOAL.get(
        n_rows, 0.02
    )
    return checks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("runs/reba-data"))
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--sizes", default="2000,10000")
    parser.add_argument("--variants", default="informative,seed-literal")
    parser.add_argument("--budget", default="cpu")
    parser.add_argument(
        "--candidates", type=json.loads, default={}, help="JSON: name -> ReBAConfig changes"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    seeds = [int(s) for s in args.seeds.split(",")]
    sizes = [int(s) for s in args.sizes.split(",")]
    task = TaskSpec("InvertedDoublePendulum-v5")
    budget = budget_for(args.budget, "InvertedDoublePendulumEnv")
    configs = {
        **{name: budget.reba_config(VARIANTS[name]) for name in args.variants.split(",") if name},
        **candidate_configs(args.candidates, budget),
    }
    source_data, target_runs = source_and_targets(args.work, task, 20_000, max(sizes), seeds)
    source = prepare(source_data)
    source_models = train_source_models(source, budget.model_config(), 0)
    report: dict[str, Any] = {"budget": budget.to_dict(), "source_rows": len(source), "runs": []}
    for n_rows in sizes:
        for seed, run in zip(seeds, target_runs, strict=True):
            target = prepare(sampling_period(run, task, n_rows))
            target_models = train_target_models(target, budget.model_config(), seed)
            for name, config in configs.items():
                started = time.perf_counter()
                pair = align_and_score(
                    "idp", source, source_models, target, target_models, config,
                    budget.similarity_actions, seed,
                )  # fmt: skip
                result = {
                    "variant": name,
                    "target_rows": n_rows,
                    "seed": seed,
                    **pair.similarity.to_dict(),
                    "diagnostics": pair.alignment.diagnostics,
                    "seconds": round(time.perf_counter() - started, 1),
                }
                result["passes"] = passes(result, n_rows)
                report["runs"].append(result)
                print(json.dumps(result), file=sys.stderr, flush=True)
    report["summary"] = summarise(report["runs"])
    print(json.dumps(report, indent=1))


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean ± std over seeds per (variant, size), and whether every seed passed."""
    summary: dict[str, Any] = {}
    for key in sorted({(r["variant"], r["target_rows"]) for r in runs}):
        group = [r for r in runs if (r["variant"], r["target_rows"]) == key]
        scores = np.array([r["score"] for r in group])
        margins = np.array([r["margin"] for r in group])
        summary[f"{key[0]} @ {key[1]}"] = {
            "score": [float(scores.mean()), float(scores.std())],
            "collapse": float(np.mean([r["reference_scores"]["collapse"] for r in group])),
            "margin": [float(margins.mean()), float(margins.std())],
            "states": {
                k: float(np.mean([r["diagnostics"]["states"][k] for r in group]))
                for k in ("reconstruction_ratio", "mapped_spread", "code_cosine")
            },
            "actions": {
                k: float(np.mean([r["diagnostics"]["actions"][k] for r in group]))
                for k in ("reconstruction_ratio", "mapped_spread", "code_cosine")
            },
            "all_seeds_pass": all(all(r["passes"].values()) for r in group),
        }
    return summary


if __name__ == "__main__":
    main()
