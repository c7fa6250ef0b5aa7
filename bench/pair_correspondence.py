"""Which pairing rule gives ReBA pairs whose states correspond? Measured on real twins.

ReBA learns the correspondence its matched pairs hold (``docs/results.md``, "Twins made on
purpose"): between two independent runs of one task, Eq. 5.10's nearest-reward pairs hold
none beyond the reward. This bench asks, before any alignment is trained, whether a richer
rule that a cross-domain pair can still use (it reads rewards and episode structure only,
never a state) would hold more:

- ``reward``: Eq. 5.10, every row of each side with the other side's row of nearest reward;
- ``window-L``: the nearest (Euclidean) vector of the row's reward and the next ``L - 1``
  rewards of its episode (padded with the episode's last reward);
- ``reward+time``: the reward beside the row's step within its episode, scaled by ``w``.

Each rule is scored by the **distance ratio** of its pairs: the mean distance between the two
raw states of a pair (each dimension in the target's standard deviations) over that of random
pairs. References: random pairs 1 by construction; ``nearest-state``, every row with the
other side's nearest state (what a pairing that could read the states would reach, the floor
of any rule here).

``python -m bench.pair_correspondence --twin LABEL=KB_FOLDER,TARGET_RUN`` (repeatable;
``bench/twin_sources.sh`` makes them) prints one JSON object: per twin and rule, the ratio
per target seed and its mean ± std.
"""

from __future__ import annotations

import argparse
import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from workers.core.dataset import Dataset
from workers.core.knowledge import KnowledgeBase

WINDOWS = (2, 5, 10, 25, 50)
TIME_WEIGHTS = (0.001, 0.01)
Pairs = tuple[NDArray[np.int64], NDArray[np.int64]]


def episode_ids(data: Dataset) -> NDArray[np.int64]:
    """Each row's episode number (an episode ends where ``terminated`` or ``truncated``)."""
    ends = (np.asarray(data.terminated) | np.asarray(data.truncated)).astype(np.int64)
    return np.concatenate([[0], np.cumsum(ends[:-1])]).astype(np.int64)


def reward_windows(data: Dataset, length: int) -> NDArray[np.float64]:
    """``(n, length)``: each row's reward and the next ``length - 1`` of its episode.

    Past the episode's (or the dataset's) last row, the last reward repeats.
    """
    rewards = np.asarray(data.rewards, dtype=np.float64)
    episodes, n = episode_ids(data), len(rewards)
    windows = np.empty((n, length))
    rows = np.arange(n)
    for offset in range(length):
        ahead = np.minimum(rows + offset, n - 1)
        inside = episodes[ahead] == episodes
        windows[:, offset] = rewards[ahead]
        if offset:
            windows[~inside, offset] = windows[~inside, offset - 1]
    return windows


def steps_in_episode(data: Dataset) -> NDArray[np.float64]:
    """Each row's step within its episode (0 at an episode's first row)."""
    episodes = episode_ids(data)
    starts = np.flatnonzero(np.r_[True, episodes[1:] != episodes[:-1]])
    return (np.arange(len(episodes)) - starts[episodes]).astype(np.float64)


def nearest_both_ways(x: NDArray[np.floating], y: NDArray[np.floating]) -> Pairs:
    """Every row of ``x`` with its nearest row of ``y`` and every row of ``y`` with ``x``'s."""
    x2, y2 = np.atleast_2d(x.T).T, np.atleast_2d(y.T).T
    y_of_x = cKDTree(y2).query(x2)[1]
    x_of_y = cKDTree(x2).query(y2)[1]
    ix = np.concatenate([np.arange(len(x2)), x_of_y]).astype(np.int64)
    iy = np.concatenate([y_of_x, np.arange(len(y2))]).astype(np.int64)
    return ix, iy


def distance_ratio(source: Dataset, target: Dataset, pairs: Pairs, seed: int = 0) -> float:
    """Mean state distance of ``pairs`` over that of as many random pairs (target std units)."""
    scale = np.asarray(target.obs).std(axis=0) + 1e-9
    ix, iy = pairs
    rng = np.random.default_rng(seed)
    jx, jy = rng.integers(0, len(source.obs), len(ix)), rng.integers(0, len(target.obs), len(ix))

    def mean_distance(a: NDArray[np.floating], b: NDArray[np.floating]) -> float:
        return float(np.linalg.norm((a - b) / scale, axis=1).mean())

    return mean_distance(source.obs[ix], target.obs[iy]) / mean_distance(
        source.obs[jx], target.obs[jy]
    )


def pair_by_reward(source: Dataset, target: Dataset) -> Pairs:
    """Eq. 5.10's rule: nearest reward, both ways."""
    return nearest_both_ways(source.rewards, target.rewards)


def pair_by_reward_window(source: Dataset, target: Dataset, length: int) -> Pairs:
    """Nearest window of ``length`` rewards, both ways."""
    return nearest_both_ways(reward_windows(source, length), reward_windows(target, length))


def pair_by_reward_and_time(source: Dataset, target: Dataset, weight: float) -> Pairs:
    """Nearest (reward, ``weight`` × step in the episode), both ways."""
    return nearest_both_ways(
        np.c_[source.rewards, weight * steps_in_episode(source)],
        np.c_[target.rewards, weight * steps_in_episode(target)],
    )


def pair_by_nearest_state(source: Dataset, target: Dataset) -> Pairs:
    """The reference: nearest state in the target's standard deviations, both ways."""
    scale = np.asarray(target.obs).std(axis=0) + 1e-9
    return nearest_both_ways(source.obs / scale, target.obs / scale)


def pairing_rules() -> dict[str, Callable[[Dataset, Dataset], Pairs]]:
    """Rule name → the pairs it matches between (source, target)."""
    rules: dict[str, Callable[[Dataset, Dataset], Pairs]] = {"reward": pair_by_reward}
    for length in WINDOWS:
        rules[f"window-{length}"] = functools.partial(pair_by_reward_window, length=length)
    for weight in TIME_WEIGHTS:
        rules[f"reward+time-{weight}"] = functools.partial(pair_by_reward_and_time, weight=weight)
    rules["nearest-state (reference)"] = pair_by_nearest_state
    return rules


def measure_twin(kb_path: Path, run: Path) -> dict[str, Any]:
    """Every rule's distance ratio per target seed of one twin, with mean ± std."""
    (entry,) = KnowledgeBase(kb_path).entries("continuous")
    source = entry.dataset()
    targets = [
        Dataset.load(folder / "dataset.npz")
        for folder in sorted(run.glob("seed_*"), key=lambda p: int(p.name[5:]))
    ]
    out: dict[str, Any] = {"source_rows": len(source.rewards),
                           "target_rows": [len(t.rewards) for t in targets]}  # fmt: skip
    for name, rule in pairing_rules().items():
        ratios = [round(distance_ratio(source, target, rule(source, target)), 4)
                  for target in targets]  # fmt: skip
        out[name] = {"per_seed": ratios, "mean": float(np.mean(ratios)),
                     "std": float(np.std(ratios, ddof=1)) if len(ratios) > 1 else 0.0}  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--twin", action="append", required=True,
                        help="LABEL=KB_FOLDER,TARGET_RUN")  # fmt: skip
    args = parser.parse_args(argv)
    results = {}
    for twin in args.twin:
        label, _, paths = twin.partition("=")
        kb_path, _, run = paths.partition(",")
        results[label] = measure_twin(Path(kb_path), Path(run))
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
