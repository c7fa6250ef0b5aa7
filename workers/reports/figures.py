"""The figures of a sequence.

The similarity heatmap, learning curves (like Fig. 5.8) and per-task Eq. 6.1 bars (like
Fig. 6.2).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from workers.core.lifelong import StepResult


def similarity_heatmap(
    rows: Sequence[str],
    columns: Sequence[str],
    values: Sequence[Sequence[float | None]],
    path: Path,
    title: str = "similarity",
) -> Path:
    """Targets × entries, each cell's value written in it (empty where not compared)."""
    array = np.array([[np.nan if v is None else v for v in row] for row in values], dtype=float)
    array = array.reshape(len(rows), len(columns))
    figure = Figure(figsize=(2.5 + 1.1 * max(len(columns), 1), 1.5 + 0.6 * max(len(rows), 1)))
    axes = figure.subplots()
    if array.size:
        image = axes.imshow(np.ma.masked_invalid(array), cmap="viridis", aspect="auto")
        figure.colorbar(image, ax=axes, label="similarity (Eq. 5.12)")
        for i, j in zip(*np.nonzero(np.isfinite(array)), strict=True):
            axes.text(j, i, f"{array[i, j]:.3g}", ha="center", va="center", color="white")
    axes.set_xticks(range(len(columns)), list(columns), rotation=30, ha="right")
    axes.set_yticks(range(len(rows)), list(rows))
    axes.set_xlabel("knowledge-base entry")
    axes.set_ylabel("target")
    axes.set_title(title)
    figure.tight_layout()
    figure.savefig(path)
    return path


def learning_curves(
    steps: Sequence[int],
    curves: Mapping[str, NDArray[np.floating]],
    path: Path,
    title: str,
    phases: Sequence[tuple[str, int]] = (),
    x_label: str = "environment steps",
) -> Path:
    """Mean ± std over seeds per method, with the phase boundaries as vertical lines."""
    figure = Figure(figsize=(6.5, 3.8))
    axes = figure.subplots()
    for name, runs in curves.items():
        runs = np.atleast_2d(runs)
        mean, std = runs.mean(axis=0), runs.std(axis=0)
        (line,) = axes.plot(steps, mean, label=name)
        axes.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    span = (max(steps) - min(steps)) if len(steps) > 1 else 1
    for step, label, height in phase_labels(phases, span):
        axes.axvline(step, color="grey", linestyle=":", linewidth=1)
        axes.text(
            step, height, f" {label}", rotation=90, va="top", fontsize=7,
            transform=axes.get_xaxis_transform(),
        )  # fmt: skip
    axes.set_xlabel(x_label)
    axes.set_ylabel("evaluation return")
    axes.set_title(title)
    axes.legend(loc="lower right")
    figure.tight_layout()
    figure.savefig(path)
    return path


def step_learning_curves(result: StepResult, method: str, path: Path, title: str) -> Path:
    """One sequence step's curves: its transfer run beside its scratch baseline, and phases."""
    discrete = result.kind == "discrete"
    curves = {"value transfer" if discrete else method: result.curves}
    if result.scratch_curves is not None:
        curves["scratch (Q-learning)" if discrete else "scratch (sac)"] = result.scratch_curves
    start = "start_episode" if discrete else "start_step"
    return learning_curves(
        result.steps, curves, path, title, [(p["name"], p[start]) for p in result.phases],
        "training episodes" if discrete else "environment steps",
    )  # fmt: skip


def phase_labels(
    phases: Sequence[tuple[str, int]], span: float, min_gap: float = 0.04
) -> list[tuple[int, str, float]]:
    """``(step, label, height)`` per phase line, so that no two labels overlap.

    Phases that start at the same step share one line and one label (FBO takes no env steps,
    so ``fbo`` and the ``training`` after it start together: ``fbo → training``). A label
    closer than ``min_gap`` of the x span to the one before it hangs lower (heights in axes
    fractions, from the top).
    """
    merged: list[tuple[int, list[str]]] = []
    for name, step in phases:
        if merged and merged[-1][0] == step:
            merged[-1][1].append(name)
        else:
            merged.append((step, [name]))
    placed: list[tuple[int, str, float]] = []
    for step, names in merged:
        height = 0.98
        if placed and step - placed[-1][0] < min_gap * span:
            height = 0.6 if placed[-1][2] > 0.6 else 0.98
        placed.append((step, " → ".join(names), height))
    return placed


def ratio_bars(labels: Sequence[str], ratios: Sequence[float | None], path: Path) -> Path:
    """Eq. 6.1 per task (undefined ratios are marked, not drawn)."""
    figure = Figure(figsize=(1.5 + 0.9 * max(len(labels), 1), 3.5))
    axes = figure.subplots()
    heights = [0.0 if r is None else r for r in ratios]
    colors = ["tab:green" if h >= 0 else "tab:red" for h in heights]
    axes.bar(range(len(labels)), heights, color=colors)
    for index, ratio in enumerate(ratios):
        axes.text(
            index,
            0,
            "n/a" if ratio is None else f"{ratio:+.2f}",
            ha="center",
            va="bottom" if (ratio or 0) >= 0 else "top",
            fontsize=8,
        )
    axes.axhline(0, color="black", linewidth=0.8)
    axes.set_xticks(range(len(labels)), list(labels), rotation=30, ha="right")
    axes.set_ylabel("total reward ratio (Eq. 6.1)")
    figure.tight_layout()
    figure.savefig(path)
    return path
