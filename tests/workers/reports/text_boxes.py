"""What a drawn figure writes, and where: every label's text and pixel box."""

from __future__ import annotations

from matplotlib.axis import Axis
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.transforms import Bbox


def _tick_labels(axis: Axis) -> list[Text]:
    """The axis' major tick labels inside its view (those drawn)."""
    low, high = sorted(axis.get_view_interval())
    locations = axis.get_majorticklocs()
    labels = axis.get_majorticklabels()
    return [t for loc, t in zip(locations, labels, strict=True) if low <= loc <= high]


def drawn_texts(figure: Figure) -> list[Text]:
    """Every visible, non-empty text of the figure, drawn at its final place.

    Titles, axis labels, tick labels (in view), texts in the axes (cell values, phase
    labels), legend entries and the figure's own (its suptitle).
    """
    if not isinstance(figure.canvas, FigureCanvasAgg):
        FigureCanvasAgg(figure)
    figure.canvas.draw()
    texts: list[Text] = list(figure.texts)
    for axes in figure.axes:
        texts += [axes.title, axes._left_title, axes._right_title]
        texts += [axes.xaxis.label, axes.yaxis.label, *axes.texts]
        texts += _tick_labels(axes.xaxis) + _tick_labels(axes.yaxis)
        if (legend := axes.get_legend()) is not None:
            texts += legend.get_texts()
    return [t for t in texts if t.get_visible() and t.get_text().strip()]


def boxes(figure: Figure, texts: list[Text]) -> list[Bbox]:
    """Each text's box in pixels (the figure drawn already)."""
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    return [t.get_window_extent(renderer) for t in texts]


def collisions(figure: Figure) -> list[str]:
    """``'a' × 'b'`` for every two texts whose boxes intersect, and every text the figure cuts."""
    texts = drawn_texts(figure)
    found = boxes(figure, texts)
    frame = figure.bbox.padded(1.0)
    clashes = [
        f"{texts[i].get_text()!r} × {texts[j].get_text()!r}"
        for i in range(len(texts))
        for j in range(i + 1, len(texts))
        if found[i].overlaps(found[j])
    ]
    cut = [
        f"{t.get_text()!r} outside the figure"
        for t, box in zip(texts, found, strict=True)
        if not (frame.contains(box.x0, box.y0) and frame.contains(box.x1, box.y1))
    ]
    return clashes + cut
