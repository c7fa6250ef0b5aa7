"""Fig. 5.6 at the ``cpu`` budget: six MuJoCo sources × six targets, Eq. 5.12 with references.

Sources: ``simknot train`` runs of the six tasks (``--runs``, one folder ``src-<label>`` each,
seed 1000 + i; 200,000 steps each in ``docs/results.md``), consolidated into a knowledge base
with ``simknot kb add --model-epochs 50``. Targets: the seed's sampling periods (10,000 steps
in IP and IDP, 50,000 in the others) of SAC runs of each target seed. Every (target, source,
seed) cell is aligned with the budget's ReBA and scored beside its reference scores and
diagnostics, and cached in ``--cells`` (default ``--work/cells``), so the run resumes and
several processes (``--seeds 0`` and ``--seeds 1``) can share the work.

Each cell also holds the entry's **screening score** (``workers.core.transfer.shortlist``: Eq.
5.12 after a short ReBA, what a step computes for a knowledge base larger than its
``shortlist``), so the summary reports how often the screening keeps the full scan's top-1
source in a shortlist of ``k`` (issue #16), beside a random shortlist's ``k / 6``.

The candidate maps compete with ReBA's as in a SimKnoT step (``workers.core.transfer.candidates``,
the budget's ``identity_candidate`` and ``dynamics_map``): the env-unit identity where the
spaces have the same sizes and the dynamics-consistent fit; where a cell has dynamics errors
the map whose transitions agree best with the source's model wins, else the best Eq. 5.12
score. A cell holds the winner's score, its ``mapping`` and the learned map's
``learned_score``; ``--learned-only`` summarises the learned maps alone (ReBA's and the
dynamics fit's, without the identity).

``python experiments/fig56.py --runs runs/fig56 --work runs/fig56/work --seeds 0,1,2``
prints the 6 × 6 mean ± std matrix, each target's twin rank and margins, as JSON.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.support.realistic_data import sac_dataset
from workers.core.correspondence.hand_written import hand_written_between
from workers.core.envs import TaskSpec
from workers.core.knowledge import KnowledgeBase, prepare
from workers.core.similarity.dynamics import SimilarityResult
from workers.core.transfer import align_and_score, budget_for
from workers.core.transfer.candidates import CANDIDATES, map_by_dynamics, prefer_best_map
from workers.core.transfer.pairwise import PairInputs, train_target_models
from workers.core.transfer.shortlist import screening_score

TASKS = {
    "ip-dense": TaskSpec("InvertedPendulum-v5", reward="dense"),
    "idp": TaskSpec("InvertedDoublePendulum-v5"),
    "hopper": TaskSpec("Hopper-v5"),
    "walker2d": TaskSpec("Walker2d-v5"),
    "halfcheetah": TaskSpec("HalfCheetah-v5"),
    "swimmer": TaskSpec("Swimmer-v5"),
}
FAMILIES = {
    "ip-dense": "InvertedPendulumEnv",
    "idp": "InvertedDoublePendulumEnv",
    "hopper": "HopperEnv",
    "walker2d": "Walker2dEnv",
    "halfcheetah": "HalfCheetahEnv",
    "swimmer": "SwimmerEnv",
}
SAMPLING = {"ip-dense": 10_000, "idp": 10_000}
"""The seed's sampling periods (§5.4.1); 50,000 for the others."""


def knowledge_base(runs: Path, work: Path) -> dict[str, Any]:
    """Label → entry, consolidating each source run once."""
    kb = KnowledgeBase(work / "kb")
    have = {Path(e.meta["source_run"]).name: e for e in kb.entries()}
    for label in TASKS:
        if f"src-{label}" not in have:
            subprocess.run(
                [sys.executable, "-m", "workers.cli.main", "kb", "add", "--kb", str(work / "kb"),
                 "--run", str(runs / f"src-{label}"), "--model-epochs", "50"],
                check=True, stdout=subprocess.DEVNULL,
            )  # fmt: skip
    return {Path(e.meta["source_run"]).name[4:]: e for e in KnowledgeBase(work / "kb").entries()}


def cell(cells: Path, target: str, source: str, seed: int) -> Path:
    """Where one (target, source, seed) result is cached."""
    return cells / f"{target}--{source}--seed{seed}.json"


def has_screening(path: Path) -> bool:
    """Whether the cached cell at ``path`` exists and holds its screening score."""
    return path.exists() and "screening" in json.loads(path.read_text())


def score_cells(
    entries: dict[str, Any],
    work: Path,
    cells: Path,
    seeds: list[int],
    budget_name: str,
    targets: list[str],
) -> None:
    """Align, score and screen every missing cell of ``seeds`` and ``targets``."""
    for seed in seeds:
        for target, task in TASKS.items():
            if target not in targets:
                continue
            missing = [s for s in TASKS if not has_screening(cell(cells, target, s, seed))]
            if not missing:
                continue
            budget = budget_for(budget_name, FAMILIES[target])
            steps = SAMPLING.get(target, 50_000)
            data = sac_dataset(work / "targets", f"{target}-{steps}-seed{seed}", task, steps, seed)
            prepared = prepare(data)
            models = train_target_models(prepared, budget.model_config(), seed)
            for source in missing:
                path = cell(cells, target, source, seed)
                result = json.loads(path.read_text()) if path.exists() else None
                entry = entries[source]
                if result is None:
                    started = time.perf_counter()
                    inputs = PairInputs(
                        entry.prepared(), entry.source_models(), prepared, models,
                        budget.similarity_actions, seed,
                    )  # fmt: skip
                    pair = align_and_score(
                        source, inputs, budget.reba_config(),
                        dynamics=budget.dynamics_map_config(),
                        hand_written=budget.hand_written(
                            task.env_id, entry.env_id, entry.bounds(), prepared.bounds
                        ),
                    )  # fmt: skip
                    pair = prefer_best_map(pair, budget.candidate_maps())
                    result = {
                        **pair.similarity.to_dict(),
                        "diagnostics": pair.alignment.diagnostics,
                        "seconds": time.perf_counter() - started,
                    }
                started = time.perf_counter()
                screened = PairInputs(
                    entry.prepared(neighbours=False), entry.source_models(), prepared, models,
                    budget.similarity_actions, seed,
                )  # fmt: skip
                result["screening"] = screening_score(
                    screened, budget.reba_config(), budget.identity_candidate
                )
                result["screening_seconds"] = time.perf_counter() - started
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(json.dumps(result))
                print(
                    f"{target} <- {source} seed {seed}: {result['score']:.4f}"
                    f" (screening {result['screening']:.4f})",
                    file=sys.stderr,
                )


def screening_of(found: dict[str, Any]) -> float:
    """A cached cell's screening score, with the identity maps' where its pair had them.

    A cell computed with the identity candidates (it has ``mapping``) screens as a step does
    (``shortlist.screening_score(identity_candidate=True)``): the best of the short ReBA's
    score and the identity references, which are the same Eq. 5.12 numbers. Cells cached
    before the screening included them hold the short ReBA's score alone.
    """
    candidates = [s for name, s in cell_maps({"score": 0.0, **found}).items() if name != "reba"]
    return float(max([found["screening"], *candidates]))


def shortlist_retention(cells: Path, seeds: list[int]) -> dict[str, Any]:
    """How often the screening keeps the full scan's top-1 source in a shortlist of ``k``.

    A case is one (target, seed) whose six cells all hold a screening score. Two rules:
    ``per_seed`` ranks the entries by that seed's screening scores; ``step`` ranks them by the
    mean over the seeds, as a sequence step does (its seeds share one shortlist). The
    reference is a random shortlist, which keeps any given entry with probability ``k / 6``.
    """
    found: dict[str, dict[int, dict[str, dict[str, float]]]] = {}
    for target in TASKS:
        for seed in seeds:
            paths = {s: cell(cells, target, s, seed) for s in TASKS}
            if all(has_screening(p) for p in paths.values()):
                found.setdefault(target, {})[seed] = {
                    s: json.loads(p.read_text()) for s, p in paths.items()
                }
    rules: dict[str, dict[str, float]] = {"per_seed": {}, "step": {}}
    misses: list[dict[str, Any]] = []
    cases = sum(len(by_seed) for by_seed in found.values())
    for k in range(1, len(TASKS)):
        kept = {"per_seed": 0, "step": 0}
        for target, by_seed in found.items():
            mean_screening = {
                s: float(np.mean([screening_of(c[s]) for c in by_seed.values()])) for s in TASKS
            }
            step_list = sorted(TASKS, key=lambda s: -mean_screening[s])[:k]
            for seed, row in by_seed.items():
                best = max(TASKS, key=lambda s: row[s]["score"])
                own = sorted(TASKS, key=lambda s: -screening_of(row[s]))[:k]
                kept["per_seed"] += best in own
                kept["step"] += best in step_list
                if k == 1 and best not in own:
                    misses.append({"target": target, "seed": seed, "full_top1": best,
                                   "screening_top1": own[0]})  # fmt: skip
        for rule in rules:
            rules[rule][str(k)] = kept[rule] / cases if cases else float("nan")
    random_reference = {str(k): k / len(TASKS) for k in range(1, len(TASKS))}
    return {"cases": cases, **rules, "random": random_reference, "top1_misses": misses}


def prior_seeds(prior: dict[str, Any], target: str, source: str) -> list[dict[str, Any]]:
    """The per-seed scores of a 2-seed summary cell (``--prior``), as cell-like records.

    A 2-seed cell's population std puts its two scores at mean ± std exactly; which seed had
    which does not change a mean or std over more seeds. Margins are kept as their mean.
    """
    found = prior.get("rows", {}).get(target, {}).get("cells", {}).get(source)
    if found is None:
        return []
    if found["seeds"] != 2:
        raise ValueError(
            f"--prior cells must have 2 seeds; {target} <- {source} has {found['seeds']}"
        )
    collapsed = [True] * found["collapsed"] + [False] * (2 - found["collapsed"])
    return [
        {"score": found["mean"] + sign * found["std"], "margin": found["margin_over_collapse"],
         "diagnostics": {"collapsed": flag}}
        for sign, flag in zip((-1.0, 1.0), collapsed, strict=True)
    ]  # fmt: skip


def cell_maps(found: dict[str, Any]) -> dict[str, float]:
    """The scores of a cached cell's maps that the current rule lets compete.

    The learned map's always; a cell computed with the identity candidates (it has
    ``mapping``) adds the ``CANDIDATES`` among its references, so cells cached under an
    earlier candidate set are summarised by today's rule.
    """
    learned = found.get("learned_score")
    maps = {"reba": float(found["score"] if learned is None else learned)}
    if "mapping" in found:
        references = found.get("reference_scores", {})
        maps.update({n: float(references[n]) for n in CANDIDATES if n in references})
    return maps


def cell_mapping(found: dict[str, Any], learned_only: bool) -> str:
    """The map a cached cell is scored with, by the rule of a SimKnoT step.

    A cell with dynamics errors: the map whose transitions agree best with the source's
    model (:func:`~workers.core.transfer.candidates.map_by_dynamics`), among the learned maps
    (ReBA's and the dynamics fit's) where ``learned_only``. A cell without (cached before the
    dynamics fit): the best-scoring map (the learned one keeps ties), ReBA's where
    ``learned_only``.
    """
    if found.get("dynamics_errors"):
        allowed = ("dynamics",) if learned_only else CANDIDATES
        return map_by_dynamics(SimilarityResult.from_dict(found), allowed)
    maps = cell_maps(found)
    if learned_only:
        return "reba"
    return max(maps, key=lambda n: (maps[n], n == "reba"))


def by_todays_bodies(found: dict[str, Any], target: str, source: str) -> dict[str, Any]:
    """A cached cell as today's candidates see it (no hand-written map between bodies).

    Where today's mappings file gives the two tasks different kinds of body (``bodies``),
    the cell's hand-written candidate is dropped: a step offers none there.
    """
    target_env, source_env = TASKS[target].env_id, TASKS[source].env_id
    if hand_written_between(target_env, source_env):
        return found
    drop = {"hand_written"}
    return {
        **found,
        "reference_scores": {k: v for k, v in found.get("reference_scores", {}).items()
                             if k not in drop},
        "dynamics_errors": {k: v for k, v in (found.get("dynamics_errors") or {}).items()
                            if k not in drop},
    }  # fmt: skip


def cell_score(found: dict[str, Any], learned_only: bool) -> float:
    """A cached cell's score: the winning map's, or the learned map's (``learned_only``)."""
    return cell_maps(found)[cell_mapping(found, learned_only)]


def summary(
    cells: Path, seeds: list[int], prior: dict[str, Any] | None = None, learned_only: bool = False
) -> dict[str, Any]:
    """Mean ± std per cell over the seeds found (and ``prior``'s), twin ranks and margins."""
    rows: dict[str, Any] = {}
    for target in TASKS:
        by_source: dict[str, Any] = {}
        for source in TASKS:
            found = [
                by_todays_bodies(json.loads(cell(cells, target, source, s).read_text()),
                                 target, source)
                for s in seeds
                if cell(cells, target, source, s).exists()
            ]  # fmt: skip
            if prior is not None:
                found += prior_seeds(prior, target, source)
            if not found:
                continue
            scores = np.array([cell_score(f, learned_only) for f in found])
            mappings = [cell_mapping(f, learned_only) for f in found]
            identity = [m in ("identity", "identity_env") for m in mappings]
            collapse = [f.get("reference_scores", {}).get("collapse") for f in found]
            margins = [
                f["margin"] if c is None else score - c
                for f, score, c in zip(found, scores, collapse, strict=True)
            ]
            by_source[source] = {
                "mean": float(scores.mean()),
                "std": float(scores.std()),
                "seeds": len(found),
                "margin_over_collapse": float(np.mean(margins)),
                "collapsed": sum(
                    bool(f["diagnostics"]["collapsed"]) and m == "reba"
                    for f, m in zip(found, mappings, strict=True)
                ),
                "identity_seeds": sum(identity),
                "dynamics_seeds": mappings.count("dynamics"),
                "hand_written_seeds": mappings.count("hand_written"),
            }
        if target not in by_source:
            continue
        order = sorted(by_source, key=lambda s: -by_source[s]["mean"])
        others = [s for s in order if s != target]
        twin = by_source[target]["mean"]
        rows[target] = {
            "cells": by_source,
            "twin_rank": order.index(target) + 1,
            "twin_gap": twin - by_source[others[0]]["mean"] if others else None,
            "twin_std": by_source[target]["std"],
            "ranking": order,
        }
    ranks = [r["twin_rank"] for r in rows.values()]
    return {
        "rows": rows,
        "twin_first": sum(r == 1 for r in ranks),
        "twin_top2": sum(r <= 2 for r in ranks),
        "targets": len(ranks),
        "shortlist_retention": shortlist_retention(cells, seeds),
    }


def markdown(report: dict[str, Any]) -> str:
    """The matrix as a Markdown table: mean ± std, twin in bold, rank and gap per target."""
    labels = list(TASKS)
    lines = [
        "| target \\ source | " + " | ".join(labels) + " | twin rank | twin − best other |",
        "|" + " --- |" * (len(labels) + 3),
    ]
    for target, row in report["rows"].items():
        cells = []
        for source in labels:
            c = row["cells"].get(source)
            text = "" if c is None else f"{c['mean']:.3f} ± {c['std']:.3f}"
            if c is not None and c["collapsed"]:
                text += " (c)"
            if c is not None and c.get("identity_seeds"):
                text += f" (id {c['identity_seeds']})"
            cells.append(f"**{text}**" if source == target and text else text)
        gap = row["twin_gap"]
        lines.append(
            f"| {target} | " + " | ".join(cells)
            + f" | {row['twin_rank']} | {'' if gap is None else f'{gap:+.3f}'} |"
        )  # fmt: skip
    lines.append("")
    lines.append(
        f"Twin first for {report['twin_first']}/{report['targets']} targets, in the top 2 for "
        f"{report['twin_top2']}/{report['targets']}; (c): some seed's alignment collapsed; "
        "(id n): an identity map's score for n seeds."
    )
    retention = report.get("shortlist_retention")
    if retention and retention["cases"]:
        ks = list(retention["random"])
        lines += [
            "",
            f"Shortlist retention over {retention['cases']} (target, seed) cases: the full "
            "scan's top-1 source among the screening's k best.",
            "",
            "| rule | " + " | ".join(f"k = {k}" for k in ks) + " |",
            "|" + " --- |" * (len(ks) + 1),
        ]
        for rule in ("per_seed", "step", "random"):
            lines.append(
                f"| {rule} | " + " | ".join(f"{retention[rule][k]:.2f}" for k in ks) + " |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("runs/fig56"))
    parser.add_argument("--work", type=Path, default=Path("runs/fig56/work"))
    parser.add_argument(
        "--cells", type=Path, help="where the cells are cached (default: --work/cells)"
    )
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--budget", default="cpu")
    parser.add_argument("--targets", default=",".join(TASKS), help="comma-separated labels")
    parser.add_argument(
        "--prior", type=Path, help="a 2-seed summary JSON of other seeds to pool with these"
    )
    parser.add_argument("--summary-only", action="store_true")
    parser.add_argument(
        "--learned-only", action="store_true", help="summarise the learned maps' scores alone"
    )
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table too")
    args = parser.parse_args()
    torch.set_num_threads(1)
    seeds = [int(s) for s in args.seeds.split(",")]
    cells = args.cells or args.work / "cells"
    if not args.summary_only:
        targets = args.targets.split(",")
        entries = knowledge_base(args.runs, args.work)
        score_cells(entries, args.work, cells, seeds, args.budget, targets)
    prior = json.loads(args.prior.read_text()) if args.prior else None
    report = summary(cells, seeds, prior, args.learned_only)
    print(json.dumps(report, indent=1))
    if args.markdown:
        print(markdown(report), file=sys.stderr)


if __name__ == "__main__":
    main()
