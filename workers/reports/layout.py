"""Text in figures that never collides: category ticks, cell values, a figure grown to fit.

Every figure here uses matplotlib's constrained layout. Category tick labels are shortened
(``labels.shorten``); x labels stay horizontal where they fit side by side and are turned
upright where they would touch (the figure grows by what they need, so the plot keeps its
size). A value written in a heatmap cell is black or white, whichever contrasts more with
the cell's colour.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.backend_bases import RendererBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.image import AxesImage
from matplotlib.text import Text
from matplotlib.transforms import Bbox

from workers.reports.labels import MAX_LABEL, shorten_all

PAD_PX = 3.0
"""The least gap, in pixels, between two labels."""


def category_ticks(
    axes: Axes, x: Sequence[str] | None = None, y: Sequence[str] | None = None
) -> None:
    """One tick per category on ``x`` and/or ``y``, labelled with the shortened names."""
    if x is not None:
        axes.set_xticks(range(len(x)), shorten_all(x, MAX_LABEL))
    if y is not None:
        axes.set_yticks(range(len(y)), shorten_all(y, MAX_LABEL))


def save(figure: Figure, path: Path) -> Path:
    """Write ``figure`` as a PNG to ``path``; the path."""
    figure.savefig(path)
    return path


def renderer_of(figure: Figure) -> RendererBase:
    """The figure laid out and drawn (without rendering): positions and sizes are final.

    The figure gets an Agg canvas (a bare ``Figure`` has none that measures text).
    """
    canvas = figure.canvas if isinstance(figure.canvas, FigureCanvasAgg) else None
    canvas = canvas or FigureCanvasAgg(figure)
    figure.draw_without_rendering()
    renderer: RendererBase = canvas.get_renderer()  # type: ignore[no-untyped-call]
    return renderer


def overlapping(boxes: Sequence[Bbox], pad: float = 0.0) -> list[tuple[int, int]]:
    """Index pairs of the boxes that intersect (or come closer than ``pad`` pixels)."""
    grown = [box.padded(pad / 2) for box in boxes]
    return [
        (i, j)
        for i in range(len(grown))
        for j in range(i + 1, len(grown))
        if grown[i].overlaps(grown[j])
    ]


def fit_x_ticks(figure: Figure, axes: Iterable[Axes]) -> None:
    """Turn every axes' x tick labels upright if any two of them would touch side by side.

    The figure first grows in height by what upright labels need beyond flat ones, so the
    plots keep their size. Call it when everything else is drawn.
    """
    axes = list(axes)
    renderer = renderer_of(figure)
    crowded, extra = False, 0.0
    for ax in axes:
        labels = [t for t in ax.get_xticklabels() if t.get_text()]
        boxes = [t.get_window_extent(renderer) for t in labels]
        crowded = crowded or bool(overlapping(boxes, PAD_PX))
        extra = max([extra, *(box.width - box.height for box in boxes)])
    if not crowded:
        return
    for ax in axes:
        ax.tick_params(axis="x", labelrotation=90)
    width, height = figure.get_size_inches()
    figure.set_size_inches(width, height + max(extra, 0.0) / figure.dpi)


def _luminance(rgb: tuple[float, float, float]) -> float:
    """Relative luminance (WCAG 2) of an sRGB colour."""
    linear = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb]
    return 0.2126 * linear[0] + 0.7152 * linear[1] + 0.0722 * linear[2]


def contrast(first: object, second: object) -> float:
    """The WCAG 2 contrast ratio of two colours (1 to 21)."""
    lighter, darker = sorted(
        (_luminance(to_rgb(first)), _luminance(to_rgb(second))),  # type: ignore[arg-type]
        reverse=True,
    )
    return (lighter + 0.05) / (darker + 0.05)


def text_colour(background: object) -> str:
    """``black`` or ``white``, whichever reads better on ``background``."""
    return "black" if contrast("black", background) >= contrast("white", background) else "white"


def annotate_cells(
    axes: Axes, image: AxesImage, texts: Sequence[tuple[int, int, str]], fontsize: float = 9
) -> list[Text]:
    """Write ``(row, column, text)`` in the image's cells, each in its cell's best colour."""
    values = image.get_array()
    assert values is not None
    written = []
    for i, j, text in texts:
        colour = text_colour(image.cmap(image.norm(values[i, j])))
        written.append(
            axes.text(j, i, text, ha="center", va="center", fontsize=fontsize, color=colour)
        )
    return written
