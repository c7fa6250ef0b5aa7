"""A similarity matrix as CSV and as a PNG heatmap (matplotlib, imported on first use)."""

from __future__ import annotations

import csv
import io

from service.schemas.similarity import SimilarityMatrixOut


def matrix_csv(matrix: SimilarityMatrixOut) -> str:
    """Header ``target,<entry labels>``; one line per target; empty cells where not compared."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["target", *(column.label for column in matrix.columns)])
    for row, values in zip(matrix.rows, matrix.values, strict=True):
        writer.writerow([row.label, *("" if v is None else repr(v) for v in values)])
    return out.getvalue()


def matrix_png(matrix: SimilarityMatrixOut) -> bytes:
    """A heatmap: targets × entries, each cell's value written in it."""
    import numpy as np
    from matplotlib.figure import Figure  # the object API: no pyplot state, no GUI backend

    values = np.array(
        [[np.nan if v is None else v for v in row] for row in matrix.values], dtype=float
    ).reshape(len(matrix.rows), len(matrix.columns))
    width = 2.5 + 1.1 * max(len(matrix.columns), 1)
    height = 1.5 + 0.6 * max(len(matrix.rows), 1)
    figure = Figure(figsize=(width, height), dpi=100)
    axes = figure.subplots()
    if values.size == 0:  # nothing compared yet: an empty frame that says so
        axes.text(0.5, 0.5, "no scores yet", ha="center", va="center", transform=axes.transAxes)
        axes.set_axis_off()
        axes.set_title(matrix.name)
        buffer = io.BytesIO()
        figure.savefig(buffer, format="png")
        return buffer.getvalue()
    image = axes.imshow(np.ma.masked_invalid(values), cmap="viridis", aspect="auto")
    axes.set_xticks(range(len(matrix.columns)), [c.label for c in matrix.columns])
    axes.set_yticks(range(len(matrix.rows)), [r.label for r in matrix.rows])
    for tick in axes.get_xticklabels():
        tick.set_rotation(30)
        tick.set_horizontalalignment("right")
    finite = values[np.isfinite(values)]
    middle = float(finite.mean()) if finite.size else 0.0
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            if np.isfinite(values[i, j]):
                color = "black" if values[i, j] > middle else "white"
                axes.text(j, i, f"{values[i, j]:.3g}", ha="center", va="center", color=color)
    axes.set_title(matrix.name)
    axes.set_xlabel("knowledge-base entry")
    axes.set_ylabel("target")
    if finite.size:
        figure.colorbar(image, ax=axes, label="similarity")
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()
