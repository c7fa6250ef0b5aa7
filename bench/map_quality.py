r"""Do the maps carry a skill? Learned maps between pairs whose true correspondence is known.

For one knowledge-base entry (a trained source) and one or more targets, per target and seed:

1. the target's data is what a run's ``sampling`` phase writes (SAC from scratch on the
   target for the budget's ``sampling_steps``, seeded), normalised as the pipeline does;
2. maps of the target into the source: ReBA's (``reba``, the budget's variant), the
   dynamics-consistent fit (``dynamics``, :mod:`workers.core.correspondence`), and the trivial
   ones: ``identity`` (env units, where the sizes match), ``constant`` (every state to the
   source data's mean, every action to the centre) and ``random`` (a random affine map); plus
   ``true`` where the target is a twin of the source's task (:mod:`workers.core.envs.twins`);
3. per map: the **skill ratio** ``(R_mapped − R_random) / (R_source − R_random)``
   (:mod:`workers.core.transfer.skill_ratio`; the source policy deterministic, through the
   map, ``--episodes`` episodes), the dynamics error (:mod:`...correspondence.dynamics_error`)
   and, where the true map is known, the map's error against it: the mean absolute difference
   over the target's rows, in units of the source data's range (states) and of the action box
   (actions).

Each (target, seed) is written to ``OUT/<target>/seed-<s>.json`` when done and not run again;
the summary (mean ± std over seeds per target and map) is printed as JSON and written to
``OUT/summary.json``; ``--markdown`` prints ``docs/results.md``'s table rows before it (a
finished run re-reads its seeds, so this is also how the table is regenerated)::

    nice python -m bench.map_quality --kb runs/maps/kb --entry 000-6d5b29f0 \
        --targets workers.core.envs.twins:InvertedPendulum-shuffled-v0 --seeds 0,1,2,3,4 \
        --out runs/maps/ip
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from workers.core.correspondence.affine import AffineMap
from workers.core.correspondence.dynamics_error import dynamics_error, model_floor
from workers.core.correspondence.fit import DynamicsMapConfig, fit_dynamics_map
from workers.core.correspondence.hand_written import hand_written_maps
from workers.core.dataset import DatasetBounds
from workers.core.envs import TaskSpec, task_family
from workers.core.envs.twins import TwinTransform, twin_of, twin_transform
from workers.core.knowledge import KnowledgeBase, KnowledgeEntry
from workers.core.knowledge.prepared import PreparedData, prepare
from workers.core.run_info import run_metadata
from workers.core.sac import SACTrainer
from workers.core.similarity.references import ConstantMap, env_identity_maps
from workers.core.transfer.budget import budget_for
from workers.core.transfer.mapping import SpaceMap, TransferredPolicy
from workers.core.transfer.pairwise import align
from workers.core.transfer.skill_ratio import policy_returns, skill_ratio


class TrueTwinMap:
    """A twin's known correspondence, between the two sides' normalised points."""

    def __init__(
        self,
        to_source: Callable[[np.ndarray], np.ndarray],
        to_target: Callable[[np.ndarray], np.ndarray],
        source: Any,
        target: Any,
    ) -> None:
        self._to_source, self._to_target = to_source, to_target
        self.source, self.target = source, target

    def y_to_x(self, y: np.ndarray) -> np.ndarray:
        """Target points to the source points the twin's transform says they are."""
        mapped: np.ndarray = self.source.normalise(self._to_source(self.target.denormalise(y)))
        return mapped

    def x_to_y(self, x: np.ndarray) -> np.ndarray:
        """Source points to target points."""
        mapped: np.ndarray = self.target.normalise(self._to_target(self.source.denormalise(x)))
        return mapped

    def to(self, device: str) -> TrueTwinMap:
        """Itself (numpy only)."""
        return self


def true_maps(
    transform: TwinTransform, source: DatasetBounds, target: DatasetBounds
) -> tuple[TrueTwinMap, TrueTwinMap]:
    """The (states, actions) maps a twin's transform defines."""
    states = TrueTwinMap(  # back to the twin: its noise variables (if any) at 0
        transform.source_obs, lambda x: np.asarray(x) @ transform.obs_matrix.T, source.obs,
        target.obs,
    )  # fmt: skip
    actions = TrueTwinMap(
        transform.source_actions, transform.twin_actions, source.actions, target.actions
    )
    return states, actions


def target_data(task: TaskSpec, seed: int, budget: Any) -> tuple[PreparedData, float]:
    """The sampling phase's data of ``task`` (SAC from scratch), and its seconds."""
    started = time.perf_counter()
    trainer = SACTrainer(task, [seed], budget.sac_config(None))
    try:
        trainer.train(budget.sampling_steps, phase="sampling")
        data = prepare(trainer.dataset(0), index=False)
    finally:
        trainer.close()
    return data, time.perf_counter() - started


def map_error(
    mapped: SpaceMap, true: SpaceMap, points: np.ndarray, to_source: bool = True
) -> float:
    """Mean absolute gap of two maps on ``points`` (normalised units of the far side)."""
    if to_source:
        return float(np.mean(np.abs(mapped.y_to_x(points) - true.y_to_x(points))))
    return float(np.mean(np.abs(mapped.x_to_y(points) - true.x_to_y(points))))


def mirror_error(
    mapped: SpaceMap, true: SpaceMap, points: np.ndarray, source: PreparedData
) -> float:
    """:func:`map_error` against the true map's mirror image (every state negated).

    InvertedPendulum is the same task with every state and the action negated, so the mirror
    of its true map respects the dynamics as well and carries the skill.
    """
    bounds = source.bounds.obs
    mirrored = bounds.normalise(-bounds.denormalise(true.y_to_x(points)))
    return float(np.mean(np.abs(mapped.y_to_x(points) - mirrored)))


def candidate_maps(
    entry: KnowledgeEntry,
    source: PreparedData,
    target: PreparedData,
    seed: int,
    budget: Any,
    with_reba: bool = True,
    dynamics_updates: int = 0,
    target_env: str = "",
) -> tuple[dict[str, tuple[SpaceMap, SpaceMap]], dict[str, Any]]:
    """Every map of the benchmark, and what fitting the learned ones cost.

    ``hand_written`` too, where the mappings file has one from ``target_env`` into the
    entry's task (:mod:`workers.core.correspondence.hand_written`).
    """
    models = entry.source_models()
    maps: dict[str, tuple[SpaceMap, SpaceMap]] = {}
    reba_seconds = None
    if with_reba:
        started = time.perf_counter()
        reba = align(source, target, budget.reba_config(None), seed)
        reba_seconds = time.perf_counter() - started
        maps["reba"] = (reba.states, reba.actions)
    config = DynamicsMapConfig(updates=dynamics_updates, model_epochs=budget.model_epochs)
    fitted = fit_dynamics_map(source, models, target, config, seed)
    maps["dynamics"] = (fitted.states, fitted.actions)
    hand_written = hand_written_maps(target_env, entry.env_id, source.bounds, target.bounds)
    if hand_written is not None:
        maps["hand_written"] = hand_written
    identity = env_identity_maps(source.bounds, target.bounds)
    if identity is not None:
        maps["identity"] = identity
    maps["constant"] = (
        ConstantMap(source.obs.mean(axis=0), target.obs.mean(axis=0)),
        ConstantMap(np.full(source.act_dim, 0.5), np.full(target.act_dim, 0.5)),
    )
    maps["random"] = (
        AffineMap.random(np.random.default_rng(seed), source.obs_dim, target.obs_dim),
        AffineMap.random(np.random.default_rng(seed + 1), source.act_dim, target.act_dim),
    )
    costs = {"reba_seconds": reba_seconds, "dynamics": fitted.summary()}
    return maps, costs


def measure_seed(
    entry: KnowledgeEntry,
    target_id: str,
    seed: int,
    profile: str,
    episodes: int,
    with_reba: bool = True,
    dynamics_updates: int = 0,
) -> dict[str, Any]:
    """One (target, seed) row: every map's skill ratio, dynamics error and true-map error."""
    torch.manual_seed(seed)
    task = TaskSpec(target_id)
    budget = budget_for(profile, task_family(task))
    source = entry.prepared(neighbours=False)
    target, sampling_seconds = target_data(task, seed, budget)
    maps, costs = candidate_maps(
        entry, source, target, seed, budget, with_reba, dynamics_updates, task.env_id
    )
    twin = twin_of(target_id)
    source_task = TaskSpec.from_dict(entry.meta["task"])
    if twin is not None and twin[0] == source_task.env_id:
        maps["true"] = true_maps(twin_transform(target_id), source.bounds, target.bounds)
    policy = entry.policy()
    random_returns = policy_returns(task, None, episodes, seed)
    own = policy_returns(source_task, lambda o: policy.act(o), episodes, seed)
    models = entry.source_models()
    rows: dict[str, Any] = {}
    for name, (states, actions) in maps.items():
        acting = TransferredPolicy(policy, states, actions, source.bounds, target.bounds)
        returns = policy_returns(task, acting, episodes, seed)
        row: dict[str, Any] = {
            "skill": skill_ratio(returns, random_returns, own).to_dict(),
            "returns": returns,
            "dynamics_error": dynamics_error(target, states, actions, models).to_dict(),
        }
        if "true" in maps:
            true_states, true_actions = maps["true"]
            row["state_error"] = map_error(states, true_states, target.obs)
            row["mirror_state_error"] = mirror_error(states, true_states, target.obs, source)
            row["action_error"] = map_error(actions, true_actions, target.actions)
        rows[name] = row
    return {
        "target": target_id,
        "seed": seed,
        "maps": rows,
        "random_returns": random_returns,
        "source_returns": own,
        "model_floor": model_floor(source, models).to_dict(),
        "sampling_seconds": sampling_seconds,
        **costs,
    }


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean ± std over seeds of each map's numbers, per target."""
    out: dict[str, Any] = {}
    for target in sorted({r["target"] for r in records}):
        rows = [r for r in records if r["target"] == target]
        per_map: dict[str, Any] = {}
        for name in sorted({name for r in rows for name in r["maps"]}):
            found = [r["maps"][name] for r in rows if name in r["maps"]]
            values = {
                "skill_ratio": [m["skill"]["ratio"] for m in found],
                "dynamics_ratio": [m["dynamics_error"]["ratio"] for m in found],
                "state_error": [m.get("state_error") for m in found],
                "mirror_state_error": [m.get("mirror_state_error") for m in found],
                "action_error": [m.get("action_error") for m in found],
            }
            per_map[name] = {k: _spread(v) for k, v in values.items()}
        starts = [r["dynamics"]["start"] for r in rows]
        per_map["dynamics"]["starts_kept"] = {s: starts.count(s) for s in sorted(set(starts))}
        out[target] = {
            "seeds": [r["seed"] for r in rows],
            "maps": per_map,
            "reba_seconds": _spread([r.get("reba_seconds") for r in rows]),
            "dynamics_seconds": _spread([r["dynamics"]["seconds"] for r in rows]),
        }
    return out


COMPARED = ("dynamics", "hand_written", "identity", "constant", "random", "true")
"""The maps a table row puts beside its headline map (each but the headline)."""
LABELS = {"hand_written": "hand-written", "random": "random affine", "true": "true map"}


def table_header(headline: str = "dynamics") -> str:
    """The header of :func:`markdown_row`'s table."""
    names = [LABELS.get(n, n) for n in COMPARED if n != headline]
    cells = [
        "target", "seeds", LABELS.get(headline, headline), "≥ 0.8", "p (> 0)", *names,
        "state error", "dynamics ratio (true)", "fit s",
    ]  # fmt: skip
    return "| " + " | ".join(cells) + " |\n" + "| --- " * len(cells) + "|"


TABLE_HEADER = table_header()


def _mean_std(values: list[float]) -> str:
    return f"{np.mean(values):.2f} ± {np.std(values):.2f}" if values else "—"


def markdown_row(target: str, rows: list[dict[str, Any]], headline: str = "dynamics") -> str:
    """One target's line of :data:`TABLE_HEADER` from its per-seed records.

    The ``headline`` map's skill ratio (the dynamics fit's by default; mean ± std, seeds at
    ≥ 0.8, and a one-sided one-sample t-test of the seeds' ratios against a random policy's
    0), beside every trivial map's;
    the state error is the smaller of the errors against the true map and its mirror image
    (a symmetry of InvertedPendulum), its mean and worst seed.
    """
    from scipy.stats import ttest_1samp

    def skills(name: str) -> list[float]:
        return [r["maps"][name]["skill"]["ratio"] for r in rows if name in r["maps"]]

    learned = skills(headline)
    p = None
    if len(learned) > 1 and np.ptp(learned) > 0:
        p = ttest_1samp(learned, 0.0, alternative="greater").pvalue
    elif len(learned) > 1:  # every seed the same: above 0 or not, without doubt
        p = 0.0 if learned[0] > 0 else 1.0
    errors = [
        min(e for e in (m.get("state_error"), m.get("mirror_state_error")) if e is not None)
        for m in (r["maps"][headline] for r in rows if headline in r["maps"])
        if m.get("state_error") is not None
    ]
    ratios = [r["maps"][headline]["dynamics_error"]["ratio"] for r in rows if headline in r["maps"]]
    true = [r["maps"]["true"]["dynamics_error"]["ratio"] for r in rows if "true" in r["maps"]]
    seconds = [r["dynamics"]["seconds"] for r in rows]
    cells = [
        target.rpartition(":")[2], str(len(rows)), f"**{_mean_std(learned)}**",
        f"{sum(v >= 0.8 for v in learned)}/{len(learned)}",
        "—" if p is None or not np.isfinite(p) else f"{p:.3f}",
        *(_mean_std(skills(n)) for n in COMPARED if n != headline),
        f"{np.mean(errors):.3f} (max {np.max(errors):.3f})" if errors else "—",
        _mean_std([v for v in ratios if v is not None])
        + (f" ({np.mean([v for v in true if v is not None]):.2f})" if true else ""),
        f"{np.mean(seconds):.1f} (max {np.max(seconds):.1f})",
    ]  # fmt: skip
    return "| " + " | ".join(cells) + " |"


def _spread(values: list[float | None]) -> dict[str, Any] | None:
    kept = [v for v in values if v is not None and np.isfinite(v)]
    if not kept:
        return None
    return {"mean": float(np.mean(kept)), "std": float(np.std(kept)), "values": values}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kb", required=True, type=Path)
    parser.add_argument("--entry", required=True, help="the source entry's id")
    parser.add_argument("--targets", required=True, help="comma-separated target env ids")
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--budget", default="cpu")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument(
        "--dynamics-updates", type=int, default=0, help="the fit's refinement (0: none)"
    )
    parser.add_argument(
        "--no-reba", action="store_true", help="leave ReBA's map out (its alignment dominates)"
    )
    parser.add_argument(
        "--markdown", action="store_true", help="also print docs/results.md's table rows"
    )
    parser.add_argument(
        "--headline", default="dynamics", choices=COMPARED[:2], help="the table's first map"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    entry = next(e for e in KnowledgeBase(args.kb).entries() if e.id == args.entry)
    records = []
    for target_id in args.targets.split(","):
        folder = args.out / target_id.rpartition(":")[2]
        folder.mkdir(parents=True, exist_ok=True)
        for seed in (int(s) for s in args.seeds.split(",")):
            path = folder / f"seed-{seed}.json"
            if not path.exists():
                record = measure_seed(
                    entry, target_id, seed, args.budget, args.episodes, not args.no_reba,
                    args.dynamics_updates,
                )  # fmt: skip
                path.write_text(json.dumps(record, indent=1))
            records.append(json.loads(path.read_text()))
    summary = {
        "entry": args.entry,
        "source_task": entry.meta["task"],
        "budget": args.budget,
        "targets": summarise(records),
        "run": run_metadata(),
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    if args.markdown:
        print(table_header(args.headline))
        for target in sorted({r["target"] for r in records}):
            rows = [r for r in records if r["target"] == target]
            print(markdown_row(target, rows, args.headline))
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
