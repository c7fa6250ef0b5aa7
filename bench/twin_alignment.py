"""Does ReBA learn the identity between a task and itself? Variants aligned on real twins.

For each twin (a knowledge base holding one entry of the task, and a ``simknot train`` run of
the same task as the target, one dataset per seed), each ReBA variant aligns the target's
first ``--rows`` transitions with the entry, as a SimKnoT step would, and is measured three
ways beside its trivial references:

- **Eq. 5.12** with its collapse and identity references (``align_and_score``);
- **distance to the identity** in env units (``bench.twin_map.identity_agreement``): the
  target's states through ``f⁻¹(g(·))`` against themselves, the source's actions through
  ``g⁻¹(f(·))`` against themselves; references: a collapsed map 1, shuffled rows 2;
- **the transferred policy's return** on the target env (``TransferredPolicy``, Algorithm 2's
  behaviour during the transfer period, deterministic), beside the source policy itself (the
  identity map), a uniform-random policy and a constant action (the action space's centre,
  how a collapsed map acts), over ``--episodes`` episodes.

A decoder trained on the source's data can only output states like the source's, and a
source collected by a trained policy covers other states than a target's first steps. What
the best such map reaches is the ``nearest_source`` reference: every target state sent to its
nearest source state (Euclidean, the source's normalised units), with its distance to the
identity and the return of the source policy acting on those states.

``python -m bench.twin_alignment --twin LABEL=KB_FOLDER,TARGET_RUN`` (repeatable; e.g.
``halfcheetah=runs/twin/kb-halfcheetah,runs/twin/tgt-halfcheetah``, as ``docs/results.md``
makes them; ``--variants informative,seed-literal``; ``--candidates '{"gp512":
{"geometry_points": 512}}'`` adds variants of the default; ``--twin
halfcheetah=runs/twin/kb-halfcheetah`` draws the targets from the entry's own data;
``--shared-bounds rewards`` normalises the target's rewards with the source's bounds).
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
from scipy.spatial import cKDTree

from bench.fig56 import FAMILIES
from bench.realistic_data import sampling_period
from bench.twin_map import identity_agreement
from workers.core.dataset import Dataset, DatasetBounds
from workers.core.envs import TaskSpec
from workers.core.envs.factory import make_env
from workers.core.knowledge import KnowledgeBase, prepare, train_source_models
from workers.core.reba.config import ReBAConfig
from workers.core.reba.pairing import pair_by_nearest_reward
from workers.core.run_info import run_metadata
from workers.core.transfer import align_and_score, budget_for
from workers.core.transfer.mapping import TransferredPolicy
from workers.core.transfer.pairwise import train_target_models

SELF_SEEDS = (0, 1, 2)
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "informative": ("informative", {}),
    "seed-literal": ("seed-literal", {}),
}


def episode_returns(task: TaskSpec, act: Any, episodes: int, seed: int) -> list[float]:
    """Undiscounted returns of ``act`` (observation → action) over ``episodes`` episodes."""
    returns = []
    for episode in range(episodes):
        env = make_env(task)
        obs, _ = env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs[None])[0])
            total += float(reward)
            done = terminated or truncated
        env.close()
        returns.append(total)
    return returns


def twin_cases(kb_path: Path, run: Path | None, rows: int) -> tuple[Any, TaskSpec, list[Dataset]]:
    """The twin entry, its task and the target run's first ``rows`` transitions per seed.

    Without a target run, the targets are ``rows`` rows of the entry's own data drawn at
    random for each of ``SELF_SEEDS``: the same distribution on both sides, where the
    identity is exactly a map that the source's decoder can learn.
    """
    (entry,) = KnowledgeBase(kb_path).entries("continuous")
    task = TaskSpec.from_dict(entry.meta["task"])
    if run is None:
        data = entry.dataset()
        draws = (np.random.default_rng(s).choice(len(data), rows, False) for s in SELF_SEEDS)
        return entry, task, [data.take(np.sort(rows_drawn)) for rows_drawn in draws]
    targets = [
        Dataset.load(folder / "dataset.npz").head(rows)
        for folder in sorted(run.glob("seed_*"), key=lambda p: int(p.name[5:]))
    ]
    return entry, task, targets


def measure_twin(
    label: str,
    kb_path: Path,
    run: Path | None,
    configs: dict[str, ReBAConfig],
    rows: int,
    episodes: int,
    budget: Any,
    seeds: list[int] | None = None,
    shared_bounds: tuple[str, ...] = (),
    source_rows: int = 0,
) -> dict[str, Any]:
    """Every variant on every target seed of one twin, and the references."""
    entry, task, targets = twin_cases(kb_path, run, rows)
    source, source_models, policy = entry.prepared(), entry.source_models(), entry.policy()
    source_data = entry.dataset()
    if source_rows:
        source_data = sampling_period(source_data, task, source_rows)
        source = prepare(source_data)
        source_models = train_source_models(source, budget.model_config(), 0)
    bounds = source_data.bounds
    rng = np.random.default_rng(0)
    source_actions = source_data.actions[rng.choice(len(source), min(5000, len(source)))]
    low, high = task_action_box(policy)
    references = {
        "source_policy": episode_returns(task, policy.act, episodes, 0),
        "random": episode_returns(
            task, lambda o: rng.uniform(low, high, (len(o), len(low))), episodes, 0
        ),
        # The action a collapsed map makes, up to which one: the box's centre at every step.
        "constant": episode_returns(
            task, lambda o: np.repeat(((low + high) / 2)[None], len(o), axis=0), episodes, 0
        ),
    }
    tree = cKDTree(source.obs)

    def nearest_source(obs: np.ndarray) -> np.ndarray:
        unit = bounds.obs.normalise(np.atleast_2d(obs))
        return source_data.obs[tree.query(unit.astype(np.float64))[1]]

    references["nearest_source_policy"] = episode_returns(
        task, lambda o: policy.act(nearest_source(o)), episodes, 0
    )
    results = []
    for seed, data in enumerate(targets):
        if seeds is not None and seed not in seeds:
            continue
        if shared_bounds:
            data = dataclasses.replace(
                data, bounds=shared_bounds_of(data.bounds, bounds, shared_bounds)
            )
        references[f"nearest_source_states_seed{seed}"] = identity_agreement(
            nearest_source(data.obs), data.obs
        )
        target = prepare(data)
        references[f"reward_pairs_seed{seed}"] = reward_pair_states(
            source_data.obs, data.obs, source.rewards, target.rewards
        )
        target_models = train_target_models(target, budget.model_config(), seed)
        for name, config in configs.items():
            started = time.perf_counter()
            pair = align_and_score(
                label, source, source_models, target, target_models, config,
                budget.similarity_actions, seed,
            )  # fmt: skip
            seconds = time.perf_counter() - started
            states = pair.alignment.states
            mapped = bounds.obs.denormalise(states.y_to_x(data.bounds.obs.normalise(data.obs)))
            acted = bounds.actions.denormalise(
                pair.alignment.actions.x_to_y(bounds.actions.normalise(source_actions))
            )
            transferred = TransferredPolicy(
                policy, states, pair.alignment.actions, bounds, data.bounds
            )
            result = {
                "variant": name,
                "seed": seed,
                **pair.similarity.to_dict(),
                "diagnostics": pair.alignment.diagnostics,
                "states_vs_identity": identity_agreement(mapped, data.obs),
                "actions_vs_identity": identity_agreement(acted, source_actions),
                "transferred_returns": episode_returns(task, transferred, episodes, 0),
                "seconds": round(seconds, 1),
            }
            results.append(result)
            print(json.dumps({"twin": label, **brief(result)}), file=sys.stderr, flush=True)
    return {"entry": entry.id, "task": task.to_dict(), "rows": rows, "references": references,
            "runs": results, "summary": summarise(results)}  # fmt: skip


def reward_pair_states(
    source_obs: np.ndarray,
    target_obs: np.ndarray,
    source_rewards: np.ndarray,
    target_rewards: np.ndarray,
) -> dict[str, float]:
    """How much Eq. 5.10's nearest-reward pairs say about which states correspond.

    ``distance_ratio``: the mean distance between the raw states of matched pairs over that
    of random pairs (each dimension scaled by the target's std): 1 when a pair shares its
    reward and nothing else. ``identical``: the fraction of pairs whose two states are equal.
    """
    ix, iy = pair_by_nearest_reward(source_rewards, target_rewards)
    scale = target_obs.std(axis=0) + 1e-9
    rng = np.random.default_rng(0)
    jx, jy = rng.integers(0, len(source_obs), len(ix)), rng.integers(0, len(target_obs), len(ix))

    def mean_distance(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.linalg.norm((a - b) / scale, axis=1).mean())

    return {
        "distance_ratio": mean_distance(source_obs[ix], target_obs[iy])
        / mean_distance(source_obs[jx], target_obs[jy]),
        "identical": float(np.mean(np.all(source_obs[ix] == target_obs[iy], axis=1))),
        "pairs": len(ix),
    }


def shared_bounds_of(
    target: DatasetBounds, source: DatasetBounds, names: tuple[str, ...]
) -> DatasetBounds:
    """The target's bounds with the source's for ``names`` (``"obs"``, ``"rewards"``)."""
    return dataclasses.replace(target, **{name: getattr(source, name) for name in names})


def task_action_box(policy: Any) -> tuple[np.ndarray, np.ndarray]:
    """The policy's action bounds as arrays."""
    return np.asarray(policy.config.action_low), np.asarray(policy.config.action_high)


def brief(result: dict[str, Any]) -> dict[str, Any]:
    """The numbers of one result that a progress line shows."""
    return {
        "variant": result["variant"],
        "seed": result["seed"],
        "score": round(result["score"], 4),
        "margin": round(result["margin"], 4),
        "identity_ref": round(result["reference_scores"].get("identity", float("nan")), 4),
        "states_err": round(result["states_vs_identity"]["relative_sq_error"], 3),
        "states_corr": round(result["states_vs_identity"]["mean_dim_correlation"], 3),
        "actions_err": round(result["actions_vs_identity"]["relative_sq_error"], 3),
        "return": round(float(np.mean(result["transferred_returns"])), 1),
        "seconds": result["seconds"],
    }


def summarise(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean ± std over seeds of each variant's numbers."""
    summary: dict[str, Any] = {}
    for name in dict.fromkeys(r["variant"] for r in results):
        group = [r for r in results if r["variant"] == name]

        def stat(values: list[float]) -> list[float]:
            return [float(np.mean(values)), float(np.std(values))]

        summary[name] = {
            "score": stat([r["score"] for r in group]),
            "margin": stat([r["margin"] for r in group]),
            "states_relative_sq_error": stat(
                [r["states_vs_identity"]["relative_sq_error"] for r in group]
            ),
            "states_mean_dim_correlation": stat(
                [r["states_vs_identity"]["mean_dim_correlation"] for r in group]
            ),
            "actions_relative_sq_error": stat(
                [r["actions_vs_identity"]["relative_sq_error"] for r in group]
            ),
            "transferred_return": stat([float(np.mean(r["transferred_returns"])) for r in group]),
            "collapsed": sum(bool(r["diagnostics"]["collapsed"]) for r in group),
            "seeds": len(group),
        }
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--twin",
        action="append",
        required=True,
        help="label=KB_FOLDER,TARGET_RUN, or label=KB_FOLDER for targets drawn from the "
        "entry's own data (repeatable)",
    )
    parser.add_argument("--variants", default="informative,seed-literal")
    parser.add_argument("--candidates", type=json.loads, default={})
    parser.add_argument("--rows", type=int, default=10_000)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--budget", default="cpu")
    parser.add_argument("--seeds", default="", help="target seed indices (default: all)")
    parser.add_argument(
        "--source-rows",
        type=int,
        default=0,
        help="align with the entry's first N transitions only, normalised and modelled on "
        "their own (the source's own sampling period); default 0: all of them",
    )
    parser.add_argument(
        "--shared-bounds",
        default="",
        help="normalise the target's rewards and/or obs with the source's bounds "
        "(comma-separated: rewards,obs); default: each dataset its own, as SimKnoT does",
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    run = run_metadata(kind="bench.twin_alignment")
    report: dict[str, Any] = {"twins": {}, "run": run}
    for twin in args.twin:
        label, paths = twin.split("=", 1)
        kb_text, _, run_text = paths.partition(",")
        kb_path, target_run = Path(kb_text), Path(run_text) if run_text else None
        budget = budget_for(args.budget, FAMILIES.get(label, "other"))
        configs = {
            name: budget.reba_config(ReBAConfig.variant(VARIANTS[name][0], **VARIANTS[name][1]))
            for name in args.variants.split(",")
            if name
        }
        for name, changes in args.candidates.items():
            configs[name] = budget.reba_config(ReBAConfig.variant("informative", **changes))
        report["twins"][label] = measure_twin(
            label, kb_path, target_run, configs, args.rows, args.episodes, budget,
            [int(i) for i in args.seeds.split(",")] if args.seeds else None,
            tuple(n for n in args.shared_bounds.split(",") if n),
            args.source_rows,
        )  # fmt: skip
        report["twins"][label]["budget"] = budget.to_dict()
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
