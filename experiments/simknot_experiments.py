"""The issue's experiments at a named budget (``cpu`` by default), printed as JSON.

1. A similarity matrix like Fig. 5.6: targets {InvertedPendulum dense, InvertedDoublePendulum}
   against sources {InvertedPendulum dense, InvertedDoublePendulum, HalfCheetah, Swimmer},
   each source trained separately (its own seed) from the target; where does the twin rank?
2. Table 5.2's ablation on InvertedDoublePendulum → InvertedDoublePendulum.
3. SimKnoT vs SAC vs SAC+FBO vs SimKnoT-LSS on InvertedPendulum dense, 5 seeds: total reward
   (area under the mean-return curve, trapezoid rule over env steps) and jumpstart (the
   evaluation return right after the transfer period and FBO, the first point where the
   methods can differ; at step 0 all start from the same scratch policy).

``python experiments/simknot_experiments.py --budget cpu --work runs/experiments``
(``--markdown docs/results.md`` also writes the tables).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from workers.core.envs import TaskSpec
from workers.core.envs.rewards import env_family
from workers.core.knowledge import KnowledgeBase, KnowledgeEntry, prepare
from workers.core.sac import SACConfig, SACTrainer
from workers.core.transfer import (
    TransferRequest,
    align_and_score,
    budget_for,
    run_transfer,
)
from workers.core.transfer.pairwise import PairInputs, train_target_models

SOURCES = {
    "IP-dense": TaskSpec("InvertedPendulum-v5", reward="dense"),
    "IDP": TaskSpec("InvertedDoublePendulum-v5"),
    "HalfCheetah": TaskSpec("HalfCheetah-v5"),
    "Swimmer": TaskSpec("Swimmer-v5"),
}
TARGETS = ("IP-dense", "IDP")
SOURCE_STEPS = {"smoke": 1000, "cpu": 20_000, "paper": 1_000_000}
METHODS = ("simknot", "simknot-lss", "sac", "sac-fbo")


def build_sources(kb_dir: Path, profile: str) -> dict[str, KnowledgeEntry]:
    kb = KnowledgeBase(kb_dir)
    if kb.entries():
        return {e.meta["label"]: e for e in kb.entries()}
    models = budget_for(profile, "HopperEnv").model_config()
    entries = {}
    for i, (label, task) in enumerate(SOURCES.items()):
        steps = SOURCE_STEPS[profile] * (2 if label in ("HalfCheetah", "Swimmer") else 1)
        trainer = SACTrainer(task, [1000 + i], SACConfig(eval_every=steps, eval_episodes=5))
        trainer.train(steps)
        entries[label] = kb.add(
            trainer.dataset(0),
            trainer.policy(0),
            task,
            trainer.env_info,
            float(trainer.curve.mean_returns()[-1, 0]),
            models,
            extra={"label": label, "steps": steps},
        )
        trainer.close()
    return entries


def target_data(task: TaskSpec, profile: str, seed: int) -> tuple[Any, Any, Any]:
    trainer = SACTrainer(task, [seed], SACConfig(eval_every=0))
    budget = budget_for(profile, env_family(trainer.envs[0]))
    trainer.train(budget.sampling_steps)
    data = prepare(trainer.dataset(0))
    models = train_target_models(data, budget.model_config(), seed)
    return data, models, budget


def similarity_matrix(entries: dict[str, KnowledgeEntry], profile: str) -> dict[str, Any]:
    rows = {}
    for label in TARGETS:
        data, models, budget = target_data(SOURCES[label], profile, seed=0)
        reba = budget.reba_config()
        rows[label] = {
            src: align_and_score(
                e.id,
                PairInputs(
                    e.prepared(), e.source_models(), data, models, budget.similarity_actions
                ),
                reba,
            ).similarity.score
            for src, e in entries.items()
        }
    ranks = {
        t: sorted(row, key=row.__getitem__, reverse=True).index(t) + 1 for t, row in rows.items()
    }
    return {"rows": rows, "twin_rank": ranks}


def ablation(entry: KnowledgeEntry, profile: str) -> dict[str, dict[str, float]]:
    data, models, budget = target_data(SOURCES["IDP"], profile, seed=0)
    variants = {
        "ReBA": {},
        "w/o A": {"alignment_loss": False},
        "w/o GP": {"geometry_loss": False},
        "w/o A and GP": {"alignment_loss": False, "geometry_loss": False},
    }
    out = {}
    for name, flags in variants.items():
        inputs = PairInputs(
            entry.prepared(), entry.source_models(), data, models, budget.similarity_actions
        )
        result = align_and_score(entry.id, inputs, replace(budget.reba_config(), **flags))
        out[name] = {"score": result.similarity.score, **result.alignment.diagnostics}
    return out


def compare_methods(
    entries: dict[str, KnowledgeEntry], profile: str, seeds: list[int], methods: list[str]
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for method in methods:
        started = time.perf_counter()
        result = run_transfer(
            TransferRequest(SOURCES["IP-dense"], list(entries.values()), method, profile, seeds)
        )
        curve = result.trainer.curve
        steps = np.asarray(curve.steps, dtype=np.float64)
        returns = curve.mean_returns()  # (points, seeds)
        area = np.trapezoid(returns, steps, axis=0)
        after = result.budget.sampling_steps + result.budget.transfer_steps
        jump_index = min(int(np.searchsorted(steps, after, side="right")), len(steps) - 1)
        labels = {e.id: lbl for lbl, e in entries.items()}
        out[method] = {
            "total_reward_mean": float(area.mean()),
            "total_reward_std": float(area.std()),
            "jumpstart_step": int(steps[jump_index]),
            "jumpstart_mean": float(returns[jump_index].mean()),
            "jumpstart_std": float(returns[jump_index].std()),
            "final_mean": float(returns[-1].mean()),
            "final_std": float(returns[-1].std()),
            "chosen": [labels.get(c) if c else None for c in result.chosen],
            "seconds": time.perf_counter() - started,
        }
        result.trainer.close()
    return out


def markdown(report: dict[str, Any]) -> str:
    lines = [
        f"# Results at the `{report['budget']}` budget",
        "",
        f"Produced by `python experiments/simknot_experiments.py --budget {report['budget']}` "
        f"in {report['seconds']:.0f} s on the 2-core CPU machine. Sources were trained "
        "separately (their own seeds): "
        + ", ".join(
            f"{label} {steps:,} steps (final return {report['source_final_returns'][label]:.1f})"
            for label, steps in report["source_steps"].items()
        )
        + ".",
        "",
        "## Similarity matrix (Eq. 5.12; rows: targets, columns: sources)",
        "",
    ]
    sources = list(SOURCES)
    lines += [
        "| target \\ source | " + " | ".join(sources) + " | twin rank |",
        "|---" * (len(sources) + 2) + "|",
    ]
    for target, row in report["similarity_matrix"]["rows"].items():
        lines.append(
            f"| {target} | "
            + " | ".join(f"{row[s]:.4f}" for s in sources)
            + f" | {report['similarity_matrix']['twin_rank'][target]} |"
        )
    lines += [
        "",
        "## Table 5.2 ablation, IDP → IDP",
        "",
        "| variant | ours | seed (1M source / 50K target rows) | state reconstruction ratio "
        "| state mapped spread |",
        "|---|---|---|---|---|",
    ]
    seed_values = {"ReBA": 0.9401, "w/o A": 0.9024, "w/o GP": 0.9305, "w/o A and GP": -0.2037}
    for name, value in report["ablation"].items():
        lines.append(
            f"| {name} | {value['score']:.4f} | {seed_values[name]} "
            f"| {value['states_reconstruction_ratio']:.2f} | {value['states_mapped_spread']:.2f} |"
        )
    lines += [
        "",
        "## InvertedPendulum (dense), 5 seeds",
        "",
        "| method | total reward (AUC) | jumpstart (step) | final return | chosen source |",
        "|---|---|---|---|---|",
    ]
    for method, r in report["methods"].items():
        lines.append(
            f"| {method} | {r['total_reward_mean']:.4g} ± {r['total_reward_std']:.3g} "
            f"| {r['jumpstart_mean']:.1f} ± {r['jumpstart_std']:.1f} "
            f"({r['jumpstart_step']}) | {r['final_mean']:.1f} ± {r['final_std']:.1f} "
            f"| {', '.join(str(c) for c in r['chosen'])} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--budget", default="cpu", choices=tuple(SOURCE_STEPS))
    parser.add_argument("--work", type=Path, default=Path("runs/experiments"))
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--markdown", type=Path, default=None)
    parser.add_argument(
        "--parts",
        default="matrix,ablation,methods",
        help="which experiments (run parts in parallel processes, then --merge)",
    )
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument(
        "--merge",
        type=Path,
        nargs="+",
        default=None,
        help="merge the JSON reports of separate runs instead of running",
    )
    args = parser.parse_args()
    report = (
        merge([json.loads(p.read_text()) for p in args.merge]) if args.merge else run_parts(args)
    )
    if args.markdown is not None:
        args.markdown.write_text(markdown(report))
    print(json.dumps(report, indent=2))


def run_parts(args: argparse.Namespace) -> dict[str, Any]:
    torch.set_num_threads(1)
    started = time.perf_counter()
    parts = set(args.parts.split(","))
    entries = build_sources(args.work / f"kb-{args.budget}", args.budget)
    report: dict[str, Any] = {
        "budget": args.budget,
        "source_steps": {label: e.meta["steps"] for label, e in entries.items()},
        "source_final_returns": {label: e.meta["final_return"] for label, e in entries.items()},
    }
    if "matrix" in parts:
        report["similarity_matrix"] = similarity_matrix(entries, args.budget)
    if "ablation" in parts:
        report["ablation"] = ablation(entries["IDP"], args.budget)
    if "methods" in parts:
        seeds = [int(s) for s in args.seeds.split(",")]
        report["methods"] = compare_methods(entries, args.budget, seeds, args.methods.split(","))
    report["seconds"] = time.perf_counter() - started
    return report


def merge(reports: list[dict[str, Any]]) -> dict[str, Any]:
    """One report from parts run separately (seconds: the longest part, run in parallel)."""
    merged: dict[str, Any] = {"methods": {}}
    for report in reports:
        merged["methods"].update(report.pop("methods", {}))
        seconds = max(merged.get("seconds", 0.0), report.pop("seconds"))
        merged.update(report)
        merged["seconds"] = seconds
    merged["methods"] = {m: merged["methods"][m] for m in METHODS if m in merged["methods"]}
    return merged


if __name__ == "__main__":
    main()
