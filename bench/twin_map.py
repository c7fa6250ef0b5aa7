"""Is a twin's learned map the identity? ReBA's maps between a task and itself, from real runs.

When the source is the target's twin (the same env), the map that carries the source's skill
is the identity. For each twin pair that ``bench.table51`` aligned (``--pairs``, one folder per
(entry, seed, target data); only the pairs whose entry is the target's twin), this maps 5,000
of the twin source's own states through the learned state map ``f⁻¹(g(·))``, its actions
through the action map, and the source policy's actions through both, and compares each with
what the identity gives (:func:`identity_agreement`), beside the same measure's trivial
references on the same rows: the identity itself, every row mapped to the mean (a collapsed
map) and the rows shuffled (a map that keeps the distribution and loses the pairing).

The states are normalised by the source's bounds on both sides (the pair's target data is not
kept with it); the mean per-dimension correlation does not depend on that choice when the map
is close to a per-dimension affine one, as a rescaled identity is::

    python -m bench.twin_map --kb runs/fig56/work/kb --targets halfcheetah,swimmer
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from bench.fig56 import TASKS
from workers.core.knowledge import KnowledgeBase
from workers.core.run_info import run_metadata
from workers.core.transfer.mapping import TransferredPolicy
from workers.core.transfer.pairwise import PairAlignment


def identity_agreement(
    mapped: NDArray[np.floating], original: NDArray[np.floating]
) -> dict[str, float]:
    """How close ``mapped`` (n, d) is to ``original`` row by row.

    ``relative_sq_error``: the mean squared distance of the rows over the original's own
    variance (identity 0, every row to the mean 1, an unrelated draw of the same distribution
    2). ``mean_dim_correlation``: the Pearson correlation of each dimension with its original,
    averaged over the dimensions that vary (identity, or any per-dimension rescaling of it, 1;
    unrelated 0; a constant dimension counts 0).
    """
    mapped, original = np.asarray(mapped, np.float64), np.asarray(original, np.float64)
    spread = np.sum((original - original.mean(axis=0)) ** 2, axis=1).mean()
    error = np.sum((mapped - original) ** 2, axis=1).mean() / max(float(spread), 1e-12)
    varying = original.std(axis=0) > 0
    correlations = []
    for j in np.flatnonzero(varying):
        if np.ptp(mapped[:, j]) == 0:  # a constant column (std is not exactly 0 then)
            correlations.append(0.0)
        else:
            correlations.append(float(np.corrcoef(mapped[:, j], original[:, j])[0, 1]))
    return {
        "relative_sq_error": float(error),
        "mean_dim_correlation": float(np.mean(correlations)) if correlations else 0.0,
    }


def references(original: NDArray[np.floating], seed: int = 0) -> dict[str, dict[str, float]]:
    """:func:`identity_agreement` of the identity, a collapsed map and shuffled rows."""
    original = np.asarray(original, np.float64)
    shuffled = original[np.random.default_rng(seed).permutation(len(original))]
    collapsed = np.broadcast_to(original.mean(axis=0), original.shape)
    return {
        "identity": identity_agreement(original, original),
        "collapse": identity_agreement(collapsed, original),
        "shuffled": identity_agreement(shuffled, original),
    }


def twin_pairs(kb: KnowledgeBase, pairs: Path, label: str, rows: int) -> dict[str, Any]:
    """Every aligned twin pair of ``label``: its score and how close it is to the identity."""
    task = TASKS[label]
    twin = next(
        e
        for e in kb.entries("continuous")
        if e.meta["task"]["env_id"] == task.env_id and e.meta["task"]["reward"] == task.reward
    )
    data, policy = twin.dataset(), twin.policy()
    picked = np.random.default_rng(0).choice(len(data), min(rows, len(data)), replace=False)
    obs, actions = data.obs[picked], data.actions[picked]
    states, unit_actions = data.bounds.obs.normalise(obs), data.bounds.actions.normalise(actions)
    acted = policy.act(obs)
    found = []
    for folder in sorted(p for p in (pairs / label).glob("*") if (p / "pair.json").exists()):
        record = json.loads((folder / "pair.json").read_text())
        if record["entry_id"] != twin.id:
            continue
        alignment = PairAlignment.load(folder)
        mapped_states = alignment.states.y_to_x(states)
        acting = TransferredPolicy(policy, alignment.states, alignment.actions, data.bounds,
                                   data.bounds)  # fmt: skip
        found.append(
            {
                "pair": folder.name,
                "score": record["similarity"]["score"],
                "margin": record["similarity"].get("margin"),
                "states": identity_agreement(mapped_states, states),
                "actions": identity_agreement(alignment.actions.x_to_y(unit_actions), unit_actions),
                "policy_actions": identity_agreement(acting(obs), acted),
            }
        )
    return {
        "twin": twin.id,
        "rows": len(picked),
        "pairs": found,
        "references": {
            "states": references(states),
            "actions": references(unit_actions),
            "policy_actions": references(acted),
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kb", type=Path, required=True)
    parser.add_argument("--pairs", type=Path, default=Path("runs/table51_pairs"))
    parser.add_argument("--targets", default="halfcheetah,swimmer")
    parser.add_argument("--rows", type=int, default=5000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    run = run_metadata(kind="bench.twin_map")
    kb = KnowledgeBase(args.kb)
    report = {
        label: twin_pairs(kb, args.pairs, label, args.rows) for label in args.targets.split(",")
    }
    print(json.dumps({"targets": report, "run": run}, indent=2))


if __name__ == "__main__":
    main()
