"""The figures of a sequence.

The similarity heatmap, learning curves (like Fig. 5.8) and per-task Eq. 6.1 bars (like
Fig. 6.2). Each ``draw_*`` returns the matplotlib ``Figure``; the function of the same name
without ``draw_`` saves it as a PNG. Axes carry the tasks' names (shortened where long),
and no two labels overlap (``workers.reports.layout``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.transforms import ScaledTranslation
from numpy.typing import NDArray

from workers.core.lifelong import StepResult
from workers.reports.labels import MAX_LABEL, shorten
from workers.reports.layout import (
    PAD_PX,
    annotate_cells,
    category_ticks,
    fit_x_ticks,
    renderer_of,
    save,
)

PHASE_FONT = 7.0
"""Font size of the phase labels."""
PHASE_LENGTH = 0.6
"""The most of the axes' height a phase label may take (from the top; the legend is below)."""
CHAR_INCHES = 0.08
"""About one character's width at 10 pt, to size a figure for its y labels."""


def _label_inches(labels: Sequence[str]) -> float:
    """About how wide the widest (shortened) label is, in inches."""
    return CHAR_INCHES * min(max((len(label) for label in labels), default=0), MAX_LABEL)


def draw_similarity_heatmap(
    rows: Sequence[str],
    columns: Sequence[str],
    values: Sequence[Sequence[float | None]],
    title: str = "similarity",
) -> Figure:
    """Targets × entries, each cell's value written in it (empty where not compared)."""
    array = np.array([[np.nan if v is None else v for v in row] for row in values], dtype=float)
    array = array.reshape(len(rows), len(columns))
    width = 2.2 + 1.1 * max(len(columns), 1) + _label_inches(rows)
    figure = Figure(figsize=(width, 1.6 + 0.6 * max(len(rows), 1)), layout="constrained")
    axes = figure.subplots()
    if array.size:
        image = axes.imshow(np.ma.masked_invalid(array), cmap="viridis", aspect="auto")
        figure.colorbar(image, ax=axes, label="similarity (Eq. 5.12)")
        finite = zip(*np.nonzero(np.isfinite(array)), strict=True)
        cells = [(i, j, f"{array[i, j]:.3g}") for i, j in finite]
        annotate_cells(axes, image, cells)
    else:  # nothing compared yet (the first step): an empty frame that says so
        axes.set(xlim=(-0.5, max(len(columns), 1) - 0.5), ylim=(max(len(rows), 1) - 0.5, -0.5))
        axes.text(0.5, 0.5, "no scores yet", ha="center", va="center", transform=axes.transAxes)
    category_ticks(axes, x=columns, y=rows)
    axes.set_xlabel("knowledge-base entry")
    axes.set_ylabel("target")
    axes.set_title(shorten(title, int(width / 0.11)))
    fit_x_ticks(figure, [axes])
    return figure


def similarity_heatmap(
    rows: Sequence[str],
    columns: Sequence[str],
    values: Sequence[Sequence[float | None]],
    path: Path,
    title: str = "similarity",
) -> Path:
    """``draw_similarity_heatmap`` saved to ``path``."""
    return save(draw_similarity_heatmap(rows, columns, values, title), path)


def draw_learning_curves(
    steps: Sequence[int],
    curves: Mapping[str, NDArray[np.floating]],
    title: str,
    phases: Sequence[tuple[str, int]] = (),
    x_label: str = "environment steps",
) -> Figure:
    """Mean ± std over seeds per method, with the phase boundaries as vertical lines."""
    figure = Figure(figsize=(6.5, 3.8), layout="constrained")
    axes = figure.subplots()
    for name, runs in curves.items():
        runs = np.atleast_2d(runs)
        mean, std = runs.mean(axis=0), runs.std(axis=0)
        (line,) = axes.plot(steps, mean, label=shorten(name, 40))
        axes.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    for step in dict.fromkeys(step for _, step in phases):
        axes.axvline(step, color="grey", linestyle=":", linewidth=1)
    axes.set_xlabel(x_label)
    axes.set_ylabel("evaluation return")
    axes.set_title(shorten(title, 60))
    if curves:
        axes.legend(loc="lower right")
    if phases:
        _label_phases(figure, axes, phases)
    return figure


def learning_curves(
    steps: Sequence[int],
    curves: Mapping[str, NDArray[np.floating]],
    path: Path,
    title: str,
    phases: Sequence[tuple[str, int]] = (),
    x_label: str = "environment steps",
) -> Path:
    """``draw_learning_curves`` saved to ``path``."""
    return save(draw_learning_curves(steps, curves, title, phases, x_label), path)


def draw_step_learning_curves(result: StepResult, method: str, title: str) -> Figure:
    """One sequence step's curves: its transfer run beside its scratch baseline, and phases."""
    discrete = result.kind == "discrete"
    curves = {"value transfer" if discrete else method: result.curves}
    if result.scratch_curves is not None:
        curves["scratch (Q-learning)" if discrete else "scratch (sac)"] = result.scratch_curves
    start = "start_episode" if discrete else "start_step"
    return draw_learning_curves(
        result.steps, curves, title, [(p["name"], p[start]) for p in result.phases],
        "training episodes" if discrete else "environment steps",
    )  # fmt: skip


def step_learning_curves(result: StepResult, method: str, path: Path, title: str) -> Path:
    """``draw_step_learning_curves`` saved to ``path``."""
    return save(draw_step_learning_curves(result, method, title), path)


def phase_labels(phases: Sequence[tuple[str, int]], min_gap: float = 0.0) -> list[tuple[int, str]]:
    """``(step, label)`` per phase label, none closer than ``min_gap`` steps to the next.

    Phases that start at the same step share one label (FBO takes no env steps, so ``fbo``
    and the ``training`` after it start together: ``fbo → training``). So do phases whose
    lines are closer than ``min_gap`` (the width of an upright label, in steps): the label
    of such a bunch stands at its first line and names them all in order.

    Args:
        phases: ``(name, start step)`` in order.
        min_gap: The least distance between two labels' steps.

    Returns:
        The labels in order; each is at least ``min_gap`` after the previous one.
    """
    bunches: list[tuple[int, int, list[str]]] = []  # first step, last step, names
    for name, step in phases:
        if bunches and step - bunches[-1][1] < max(min_gap, 1e-12):
            first, _, names = bunches[-1]
            bunches[-1] = (first, step, names if names[-1] == name else [*names, name])
        else:
            bunches.append((step, step, [name]))
    return [(first, " → ".join(names)) for first, _, names in bunches]


def _label_phases(figure: Figure, axes: Axes, phases: Sequence[tuple[str, int]]) -> None:
    """Upright phase labels at the top of the axes, right of their lines, never touching.

    Measured once laid out: the width of an upright label sets how close two lines may be
    and still have labels of their own (``phase_labels``); the x range first grows to the
    right if a label at the last line would stick out, and a label longer than
    ``PHASE_LENGTH`` of the axes' height is shortened.
    """
    offset = ScaledTranslation(2 / 72, 0, figure.dpi_scale_trans)
    transform = axes.get_xaxis_transform() + offset
    probe = axes.text(0, 0.98, "Ag", rotation=90, va="top", fontsize=PHASE_FONT)
    renderer = renderer_of(figure)
    frame = axes.get_window_extent(renderer)
    need = probe.get_window_extent(renderer).width + 2 / 72 * figure.dpi + PAD_PX
    probe.remove()
    low, high = axes.get_xlim()
    last = max(step for _, step in phases)
    if (last - low) / (high - low) * frame.width + need > frame.width:  # room on the right
        high = low + (last - low) * frame.width / (frame.width - need)
        axes.set_xlim(low, high)
    placed = phase_labels(phases, need * (high - low) / frame.width)
    style: dict[str, Any] = {"rotation": 90, "va": "top", "ha": "left", "fontsize": PHASE_FONT}
    texts = [axes.text(step, 0.98, label, transform=transform, **style) for step, label in placed]
    longest = PHASE_LENGTH * frame.height
    for text in texts:
        label = text.get_text()
        while len(label) > 3 and text.get_window_extent(renderer).height > longest:
            label = shorten(label, len(label) - 2)
            text.set_text(label)


def draw_ratio_bars(labels: Sequence[str], ratios: Sequence[float | None]) -> Figure:
    """Eq. 6.1 per task, its value at the end of its bar (undefined ratios: ``n/a``)."""
    figure = Figure(figsize=(1.8 + 0.9 * max(len(labels), 1), 3.5), layout="constrained")
    axes = figure.subplots()
    heights = [0.0 if r is None else r for r in ratios]
    colors = ["tab:green" if h >= 0 else "tab:red" for h in heights]
    axes.bar(range(len(labels)), heights, color=colors)
    for index, ratio in enumerate(ratios):
        height = 0.0 if ratio is None else ratio
        axes.annotate(
            "n/a" if ratio is None else f"{ratio:+.2f}", (index, height),
            xytext=(0, 2 if height >= 0 else -2), textcoords="offset points",
            ha="center", va="bottom" if height >= 0 else "top", fontsize=8,
        )  # fmt: skip
    axes.axhline(0, color="black", linewidth=0.8)
    axes.margins(y=0.2)  # room for the values beyond the longest bars
    category_ticks(axes, x=labels)
    axes.set_ylabel("total reward ratio (Eq. 6.1)")
    fit_x_ticks(figure, [axes])
    return figure


def ratio_bars(labels: Sequence[str], ratios: Sequence[float | None], path: Path) -> Path:
    """``draw_ratio_bars`` saved to ``path``."""
    return save(draw_ratio_bars(labels, ratios), path)
