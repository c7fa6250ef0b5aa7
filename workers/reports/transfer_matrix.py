"""The realised-transfer matrix as a figure and a Markdown table.

Left: Eq. 5.12 similarity per (target, source); right: the Eq. 6.1 each forced source
realised against scratch. Each target's chosen source (highest similarity) is boxed on both
sides, its best (highest realised) starred, and its ρ and regret are in the row labels.
Sources are the matrix's source labels (a transfer-matrix job's: the entries' task names,
``workers.reports.labels``), targets the targets' names.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from workers.reports.labels import shorten
from workers.reports.layout import annotate_cells, category_ticks, fit_x_ticks, save


def _grid(matrix: dict[str, Any], key: str, sources: list[str]) -> np.ndarray:
    return np.array(
        [
            [np.nan if (v := row["cells"].get(s, {}).get(key)) is None else v for s in sources]
            for row in matrix["rows"]
        ],
        dtype=float,
    ).reshape(len(matrix["rows"]), len(sources))


def matrix_sources(matrix: dict[str, Any]) -> list[str]:
    """Every source any row has, in first-seen order."""
    return list(dict.fromkeys(s for row in matrix["rows"] for s in row["cells"]))


def _fmt(value: float | None, spec: str = "+.2f") -> str:
    return "n/a" if value is None else format(value, spec)


def _panel(
    figure: Figure, axes: Axes, matrix: dict[str, Any], key: str, name: str, cmap: str
) -> None:
    """One side: ``key`` per (target, source), chosen sources boxed, best ones starred."""
    sources, rows = matrix_sources(matrix), matrix["rows"]
    grid = _grid(matrix, key, sources)
    if grid.size and np.isfinite(grid).any():
        bound = np.nanmax(np.abs(grid)) if key == "realised" else None
        image = axes.imshow(
            np.ma.masked_invalid(grid), cmap=cmap, aspect="auto",
            vmin=-bound if bound else None, vmax=bound,
        )  # fmt: skip
        figure.colorbar(image, ax=axes, label=name, location="bottom", shrink=0.6)
        cells = [
            (i, j, f"{grid[i, j]:.2f}" + ("*" if rows[i]["best"] == sources[j] else ""))
            for i, j in zip(*np.nonzero(np.isfinite(grid)), strict=True)
        ]
        annotate_cells(axes, image, cells, fontsize=8)
    for i, row in enumerate(rows):
        if row["chosen"] in sources:
            j = sources.index(row["chosen"])
            axes.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="black", lw=2))
    axes.set_xlabel("source (forced)")
    axes.set_title(name)


def draw_transfer_matrix(matrix: dict[str, Any], title: str) -> Figure:
    """Similarity and realised transfer side by side, sources and targets by name."""
    sources, rows = matrix_sources(matrix), matrix["rows"]
    labels = [
        f"{shorten(r['target'])}  (ρ {_fmt(r['spearman'])}, regret {_fmt(r['regret'], '.2f')})"
        for r in rows
    ]
    width = 2.5 + 0.9 * max(len(sources), 1)
    figure = Figure(figsize=(2 * width + 4.0, 3.6 + 0.5 * max(len(rows), 1)), layout="constrained")
    panels = figure.subplots(1, 2)
    _panel(figure, panels[0], matrix, "similarity", "similarity (Eq. 5.12)", "viridis")
    _panel(figure, panels[1], matrix, "realised", "realised transfer (Eq. 6.1)", "RdYlGn")
    category_ticks(panels[0], x=sources)
    panels[0].set_yticks(range(len(rows)), labels)  # the target shortened, ρ and regret whole
    category_ticks(panels[1], x=sources, y=[r["target"] for r in rows])
    figure.suptitle(
        f"{title}: mean ρ {_fmt(matrix['mean_spearman'])}, "
        f"mean regret {_fmt(matrix['mean_regret'], '.2f')} (a random choice's "
        f"{_fmt(matrix.get('mean_random_choice_regret'), '.2f')})  (box: chosen, *: best)"
    )
    fit_x_ticks(figure, panels)
    return figure


def transfer_matrix_figure(matrix: dict[str, Any], path: Path, title: str) -> Path:
    """``draw_transfer_matrix`` saved to ``path``."""
    return save(draw_transfer_matrix(matrix, title), path)


def transfer_matrix_markdown(matrix: dict[str, Any]) -> str:
    """Per target: similarity ± std / realised Eq. 6.1 ± std per source, ρ, regret."""
    sources = matrix_sources(matrix)
    lines = [
        "| target \\ source | "
        + " | ".join(sources)
        + " | ρ | chosen | best | regret (a random choice's) |",
        "|" + " --- |" * (len(sources) + 5),
    ]
    for row in matrix["rows"]:
        cells = []
        for source in sources:
            c = row["cells"].get(source)
            if c is None:
                cells.append("")
                continue
            mark = " (collapsed)" if c["collapsed"] else ""
            if c.get("seeds_beating_trivial") is not None:  # older matrices lack it
                mark += f", {c['seeds_beating_trivial']} > trivial"
            if c.get("identity_seeds"):
                mark += f", identity × {c['identity_seeds']}"
            if c.get("dynamics_seeds"):
                mark += f", dynamics × {c['dynamics_seeds']}"
            if c.get("hand_written_seeds"):
                mark += f", hand-written × {c['hand_written_seeds']}"
            if c.get("skill_ratio") is not None:
                mark += f", skill {c['skill_ratio']:.2f}"
            cells.append(
                f"{c['similarity']:.3f} ± {c['similarity_std']:.3f} / "
                f"{_fmt(c['realised'])} ± {_fmt(c['realised_std'], '.2f')}{mark}"
            )
        lines.append(
            f"| {row['target']} | " + " | ".join(cells)
            + f" | {_fmt(row['spearman'])} | {row['chosen']} | {row['best']} "
            f"| {_fmt(row['regret'], '.2f')} ({_fmt(row.get('random_choice_regret'), '.2f')}) |"
        )  # fmt: skip
    lines.append("")
    lines.append(
        f"Mean ρ {_fmt(matrix['mean_spearman'])} (a random ranking's: 0), mean regret "
        f"{_fmt(matrix['mean_regret'], '.3f')} (a random choice's: "
        f"{_fmt(matrix.get('mean_random_choice_regret'), '.3f')}), chosen = best for "
        f"{matrix['chosen_is_best']} of {matrix['targets']} targets (a random choice: "
        f"{_fmt(matrix.get('random_choice_is_best'), '.2f')}). "
        "Cells: similarity (Eq. 5.12) ± std over seeds / realised Eq. 6.1 ± std; "
        '"k > trivial": the seeds whose transferred policy beat a uniform-random and a '
        "constant policy in the transfer period."
    )
    return "\n".join(lines) + "\n"
