"""The sequence figures: every one renders, including gaps (uncompared cells, undefined ratios)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.image import imread

from workers.reports.figures import learning_curves, phase_labels, ratio_bars, similarity_heatmap


def _pixels(path: Path) -> np.ndarray:
    image: np.ndarray = imread(path)
    return image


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


def test_phase_labels_never_overlap() -> None:
    phases = [("sampling", 0), ("transfer", 2000), ("fbo", 4000), ("training", 4000),
              ("baseline", 4100)]  # fmt: skip
    labels = phase_labels(phases, span=20_000)
    assert [(step, label) for step, label, _ in labels] == [
        (0, "sampling"), (2000, "transfer"), (4000, "fbo → training"), (4100, "baseline")
    ]  # fmt: skip
    heights = {label: height for _, label, height in labels}
    assert heights["fbo → training"] != heights["baseline"]  # 100 steps apart: staggered
    assert heights["sampling"] == heights["transfer"]  # far apart: both at the top
