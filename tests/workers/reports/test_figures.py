"""The sequence figures: every one renders, including gaps (uncompared cells, undefined ratios).

And they read: axes carry the tasks' names (shortened where long), no two labels' boxes
intersect (tick labels, phase labels, cell values, titles, legends) for realistic inputs, and
a value written in a heatmap cell contrasts with the cell.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread

from tests.workers.reports.text_boxes import collisions, drawn_texts
from workers.reports.figures import (
    draw_learning_curves,
    draw_ratio_bars,
    draw_similarity_heatmap,
    learning_curves,
    phase_labels,
    ratio_bars,
    similarity_heatmap,
)
from workers.reports.labels import MAX_LABEL
from workers.reports.layout import contrast

MUJOCO = ["InvertedPendulum-v5", "InvertedDoublePendulum-v5", "HalfCheetah-v5", "Hopper-v5",
          "Walker2d-v5", "Swimmer-v5", "ip-dense-again"]  # fmt: skip
LABELS = [f"{i}: {name}" for i, name in enumerate(MUJOCO)]
PHASES = [("sampling", 0), ("transfer", 300), ("fbo", 500), ("training", 500)]
"""sampling 0–300, transfer 300–500, fbo 500–500, training 500–1000."""
SHORT = [("sampling", 0), ("transfer", 20), ("fbo", 40), ("training", 40)]
"""A smoke budget's: sampling and transfer 20 steps each of 1000."""


def _pixels(path: Path) -> np.ndarray:
    image: np.ndarray = imread(path)
    return image


def _similarity(n: int, seed: int = 0) -> list[list[float | None]]:
    """A sequence's lower triangle: step i compared with the entries of steps before it."""
    rng = np.random.default_rng(seed)
    return [[float(rng.uniform(0.3, 1.0)) if j < i else None for j in range(n - 1)]
            for i in range(n)]  # fmt: skip


def _curves(n: int = 21) -> tuple[list[int], dict[str, np.ndarray]]:
    rng = np.random.default_rng(1)
    steps = list(np.linspace(0, 1000, n).astype(int))
    runs = {"simknot": rng.normal(size=(3, n)).cumsum(axis=1) + 5,
            "scratch (sac)": rng.normal(size=(3, n)).cumsum(axis=1)}  # fmt: skip
    return steps, runs


def _ticks(figure: Figure, axis: str, index: int = 0) -> list[str]:
    axes = figure.axes[index]
    labels = axes.get_xticklabels() if axis == "x" else axes.get_yticklabels()
    return [t.get_text() for t in labels]


def _phase_texts(figure: Figure) -> list[str]:
    return [t.get_text() for t in figure.axes[0].texts]


def test_the_heatmap_leaves_uncompared_cells_empty(tmp_path: Path) -> None:
    path = similarity_heatmap(
        ["0: ip", "1: idp", "2: ip again"],
        ["0: ip", "1: idp"],
        [[None, None], [0.91, None], [0.96, 0.98]],
        tmp_path / "similarity.png",
    )
    image = _pixels(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert image[..., :3].std() > 0.05  # something is drawn


def test_an_empty_heatmap_still_renders(tmp_path: Path) -> None:
    path = similarity_heatmap(["0: ip"], [], [[]], tmp_path / "empty.png")
    assert path.stat().st_size > 0


def test_curves_take_one_seed_or_many_and_phase_lines(tmp_path: Path) -> None:
    steps = [0, 100, 200, 300]
    curves = {"simknot": np.array([[1.0, 2.0, 3.0, 4.0], [1.5, 2.5, 2.0, 5.0]]),
              "scratch (sac)": np.array([0.5, 1.0, 1.5, 2.0])}  # fmt: skip
    path = learning_curves(
        steps, curves, tmp_path / "curves.png", "1: idp", [("sampling", 0), ("training", 200)]
    )
    assert _pixels(path).shape[1] > 300


def test_ratio_bars_mark_undefined_ratios(tmp_path: Path) -> None:
    path = ratio_bars(["0: a", "1: b", "2: c"], [0.2, None, -0.4], tmp_path / "ratios.png")
    assert _pixels(path)[..., :3].std() > 0.05


def test_the_heatmap_axes_carry_the_task_names() -> None:
    figure = draw_similarity_heatmap(LABELS, LABELS[:-1], _similarity(len(LABELS)))
    assert _ticks(figure, "x") == LABELS[:-1]
    assert _ticks(figure, "y") == LABELS


def test_ratio_bars_carry_the_task_names() -> None:
    figure = draw_ratio_bars(LABELS, [0.2, None, -0.4, 0.1, 0.5, -0.1, 0.3])
    assert _ticks(figure, "x") == LABELS
    assert {"n/a", "+0.20", "-0.40"} <= {t.get_text() for t in drawn_texts(figure)}


def test_long_names_are_shortened_and_stay_apart() -> None:
    long = [f"{i}: {name}-with-a-much-longer-suffix-{i}" for i, name in enumerate(MUJOCO)]
    figure = draw_similarity_heatmap(long, long[:-1], _similarity(len(long)))
    shown = _ticks(figure, "y")
    assert all(len(label) <= MAX_LABEL for label in shown)
    assert len(set(shown)) == len(shown)  # shortened in the middle: start and end kept
    assert [s.split(":")[0] for s in shown] == [str(i) for i in range(len(long))]
    assert all(s.endswith(f"-{i}") for i, s in enumerate(shown))
    assert collisions(figure) == []


FIGURES: dict[str, Callable[[], Figure]] = {
    "heatmap": lambda: draw_similarity_heatmap(LABELS, LABELS[:-1], _similarity(len(LABELS))),
    "heatmap, one row": lambda: draw_similarity_heatmap(LABELS[1:2], LABELS[:1], [[0.9]]),
    "heatmap, empty": lambda: draw_similarity_heatmap(LABELS[:1], [], [[]]),
    "ratio bars": lambda: draw_ratio_bars(LABELS, [0.2, None, -0.4, 0.1, 0.5, -0.1, 0.3]),
    "ratio bars, short": lambda: draw_ratio_bars(["0: a", "1: b"], [0.2, -0.3]),
    "curves, phases": lambda: draw_learning_curves(*_curves(), "6: ip-dense-again", PHASES),
    "curves, short phases": lambda: draw_learning_curves(*_curves(), "1: Hopper-v5", SHORT),
    "curves, many tiny phases": lambda: draw_learning_curves(
        *_curves(), "2: Walker2d-v5", [(f"phase-{k}", 5 * k) for k in range(12)]
    ),
    "curves, a phase at the end": lambda: draw_learning_curves(
        *_curves(), "3: Swimmer-v5", [*PHASES, ("baseline", 1000)]
    ),
}


@pytest.mark.parametrize("name", list(FIGURES))
def test_no_two_labels_collide(name: str) -> None:
    figure = FIGURES[name]()
    assert collisions(figure) == []


def test_phase_labels_name_every_phase_by_its_line() -> None:
    figure = draw_learning_curves(*_curves(), "6: ip-dense-again", PHASES)
    assert _phase_texts(figure) == ["sampling", "transfer", "fbo → training"]
    lines = sorted({float(line.get_xdata()[0]) for line in figure.axes[0].lines[2:]})
    assert lines == [0.0, 300.0, 500.0]


def test_phases_too_close_for_labels_of_their_own_share_one() -> None:
    phases = [(f"phase-{k}", 5 * k) for k in range(12)]
    figure = draw_learning_curves(*_curves(), "2: Walker2d-v5", phases)
    (label,) = _phase_texts(figure)  # 5 steps of 1000 apart: one bunch, one label
    assert label.startswith("phase-0 → ") and label.endswith(" → phase-11")  # shortened
    assert collisions(figure) == []


def test_phase_labels_never_overlap() -> None:
    phases = [("sampling", 0), ("transfer", 2000), ("fbo", 4000), ("training", 4000),
              ("baseline", 4100)]  # fmt: skip
    assert phase_labels(phases) == [
        (0, "sampling"), (2000, "transfer"), (4000, "fbo → training"), (4100, "baseline")
    ]  # fmt: skip
    # A label 300 steps wide: 100 steps after fbo → training, baseline joins its label.
    assert phase_labels(phases, min_gap=300) == [
        (0, "sampling"), (2000, "transfer"), (4000, "fbo → training → baseline")
    ]  # fmt: skip
    # Lines chained closer than the gap make one bunch; the next label is a gap away.
    chained = phase_labels([(f"p{k}", 200 * k) for k in range(6)], min_gap=300)
    assert chained == [(0, "p0 → p1 → p2 → p3 → p4 → p5")]
    spaced = phase_labels([("a", 0), ("b", 200), ("c", 500), ("d", 1000)], min_gap=300)
    assert spaced == [(0, "a → b"), (500, "c"), (1000, "d")]
    steps = [step for step, _ in spaced]
    assert all(b - a >= 300 for a, b in itertools.pairwise(steps))


def test_values_in_heatmap_cells_contrast_with_their_cells() -> None:
    values: list[list[float | None]] = [[0.30, 0.62], [0.78, 0.99], [0.45, 0.95]]
    figure = draw_similarity_heatmap(LABELS[:3], LABELS[:2], values)
    axes = figure.axes[0]
    image = axes.images[0]
    cells: Any = image.get_array()
    assert len(axes.texts) == 6
    for text in axes.texts:
        j, i = (round(v) for v in text.get_position())
        background = image.cmap(image.norm(cells[i, j]))
        assert contrast(text.get_color(), background) >= 4.5, (text.get_text(), background)
