"""A similarity matrix as JSON, CSV and a PNG heatmap, each with a content ETag.

Each representation is encoded once per version of a matrix and cached (by matrix,
``updated_at`` and media type, within ``CACHE_BYTES``). The heatmap costs about the same
whatever the matrix's size: the figure has a bounded size, at most ``TICK_LABELS`` labels per
axis, and values written in the cells only up to ``ANNOTATED_CELLS`` cells; matrices with more
than ``MAX_PNG_SIDE`` rows or columns are refused (their JSON and CSV are there). Matplotlib
(imported on first use, object API only, no pyplot state) is not thread-safe, so one heatmap
is drawn at a time in a process.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from datetime import datetime
from typing import TYPE_CHECKING, Any, Final

from service.errors import InvalidInput
from service.schemas.similarity import SimilarityMatrixOut

if TYPE_CHECKING:
    from matplotlib.axes import Axes

MAX_PNG_SIDE: Final = 200
"""The most rows, and the most columns, of a matrix drawn as a PNG (above: 422)."""
ANNOTATED_CELLS: Final = 100
"""Up to this many cells, each cell's value is written in it."""
TICK_LABELS: Final = 20
"""The most labelled rows (and columns); beyond, every k-th is labelled."""
CACHE_BYTES: Final = 64 * 1024 * 1024
"""How many bytes of encoded matrices (JSON, CSV, PNG) a process keeps."""
HEATMAP_VERSION: Final = "2"
"""Part of every heatmap's ETag: bump it when the drawing changes."""

PNG = "image/png"
CSV = "text/csv"
JSON = "application/json"


@dataclass(frozen=True)
class Representation:
    """One representation of a matrix: its media type, ETag and bytes.

    ``body`` is ``None`` for a heatmap not drawn yet (``draw`` draws it).
    """

    media_type: str
    etag: str
    body: bytes | None
    matrix: SimilarityMatrixOut


Key = tuple[int, datetime, str]
"""A representation's cache key: the matrix, its ``updated_at`` and the media type.

Every write that changes a matrix moves its ``updated_at`` (``SimilarityStore`` relies on
that too), so a key names one content.
"""


class _Cache:
    """Encoded representations (ETag and bytes), least recently used out first."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._items: OrderedDict[Key, tuple[str, bytes]] = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: Key) -> tuple[str, bytes] | None:
        with self._lock:
            item = self._items.get(key)
            if item is not None:
                self._items.move_to_end(key)
            return item

    def put(self, key: Key, etag: str, body: bytes) -> None:
        with self._lock:
            if key in self._items or len(body) > self.max_bytes:
                return
            self._items[key] = (etag, body)
            self._bytes += len(body)
            while self._bytes > self.max_bytes:
                self._bytes -= len(self._items.popitem(last=False)[1][1])


_CACHE = _Cache(CACHE_BYTES)
_MATPLOTLIB = threading.Lock()


def _etag(*parts: bytes) -> str:
    digest = hashlib.sha256()
    for part in parts:
        digest.update(part)
    return f'"{digest.hexdigest()[:32]}"'


def _key(matrix: SimilarityMatrixOut, media_type: str) -> Key:
    return (matrix.id, matrix.updated_at, media_type)


def represent(matrix: SimilarityMatrixOut, media_type: str, field: str) -> Representation:
    """``matrix`` as ``media_type``, with its ETag: encoded, cached, or a heatmap undrawn.

    Args:
        matrix: The matrix.
        media_type: ``application/json``, ``text/csv`` or ``image/png``.
        field: What asked for the media type (``format`` or ``Accept``), for a 422.

    Raises:
        InvalidInput: a PNG of a matrix with more than ``MAX_PNG_SIDE`` rows or columns.
    """
    if media_type == PNG:
        check_png_size(matrix, field)
    cached = _CACHE.get(_key(matrix, media_type))
    if cached is not None:
        return Representation(media_type, cached[0], cached[1], matrix)
    if media_type == PNG:
        etag = _etag(HEATMAP_VERSION.encode(), _heatmap_content(matrix))
        return Representation(PNG, etag, None, matrix)
    body = matrix_csv(matrix).encode() if media_type == CSV else matrix.model_dump_json().encode()
    etag = _etag(media_type.encode(), body)
    _CACHE.put(_key(matrix, media_type), etag, body)
    return Representation(media_type, etag, body, matrix)


def draw(representation: Representation) -> Representation:
    """The heatmap drawn (one at a time in a process) and cached."""
    key = _key(representation.matrix, PNG)
    cached = _CACHE.get(key)  # drawn by another request meanwhile?
    png = cached[1] if cached is not None else matrix_png(representation.matrix)
    _CACHE.put(key, representation.etag, png)
    return replace(representation, body=png)


def check_png_size(matrix: SimilarityMatrixOut, field: str) -> None:
    """Refuse a heatmap of more than ``MAX_PNG_SIDE`` rows or columns (422 on ``field``)."""
    rows, columns = len(matrix.rows), len(matrix.columns)
    if rows > MAX_PNG_SIDE or columns > MAX_PNG_SIDE:
        raise InvalidInput(
            field,
            f"a PNG is drawn for at most {MAX_PNG_SIDE}×{MAX_PNG_SIDE} cells and matrix "
            f"{matrix.id} has {rows}×{columns}; read it as JSON or CSV "
            f"(/api/v1/similarity-matrices/{matrix.id}?format=json or ?format=csv)",
        )


def _heatmap_content(matrix: SimilarityMatrixOut) -> bytes:
    """What the heatmap shows: name, labels and values (not details or timestamps)."""
    shown = [
        matrix.name,
        [r.label for r in matrix.rows],
        [c.label for c in matrix.columns],
        [c.entry_id for c in matrix.columns],
        matrix.values,
    ]
    return json.dumps(shown, separators=(",", ":")).encode()


def matrix_csv(matrix: SimilarityMatrixOut) -> str:
    """Header ``target,<entry labels>``; one line per target; empty cells where not compared."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["target", *(column.label for column in matrix.columns)])
    for row, values in zip(matrix.rows, matrix.values, strict=True):
        writer.writerow([row.label, *("" if v is None else repr(v) for v in values)])
    return out.getvalue()


def matrix_png(matrix: SimilarityMatrixOut) -> bytes:
    """A heatmap: targets × entries (values in the cells of small ones), one at a time."""
    with _MATPLOTLIB:
        return _draw_heatmap(matrix)


def _draw_heatmap(matrix: SimilarityMatrixOut) -> bytes:
    import numpy as np
    from matplotlib.figure import Figure  # the object API: no pyplot state, no GUI backend

    n_rows, n_columns = len(matrix.rows), len(matrix.columns)
    values = np.array(
        [[np.nan if v is None else v for v in row] for row in matrix.values], dtype=float
    ).reshape(n_rows, n_columns)
    width = min(max(3.0 + 0.6 * n_columns, 6.0), 12.0)
    height = min(max(2.2 + 0.4 * n_rows, 4.0), 9.0)
    figure = Figure(figsize=(width, height), dpi=100)
    axes = figure.subplots()
    labelled = False
    axes.set_title(matrix.name[:80])
    if values.size == 0:  # nothing compared yet: an empty frame that says so
        axes.text(0.5, 0.5, "no scores yet", ha="center", va="center", transform=axes.transAxes)
        axes.set_axis_off()
    else:
        image = axes.imshow(
            np.ma.masked_invalid(values), cmap="viridis", aspect="auto", interpolation="nearest"
        )
        labelled = _label_axes(axes, matrix)
        if values.size <= ANNOTATED_CELLS:
            _annotate(axes, values)
        if np.isfinite(values).any():
            figure.colorbar(image, ax=axes, label="similarity")
    if values.size == 0 or labelled:
        figure.tight_layout()  # long labels: fit them (a second layout pass)
    else:
        figure.subplots_adjust(left=0.8 / width, right=0.98, bottom=0.7 / height, top=0.92)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", pil_kwargs={"compress_level": 1})
    return buffer.getvalue()


def _every(n: int) -> list[int]:
    """At most ``TICK_LABELS`` evenly spaced indices of ``n``."""
    return list(range(0, n, -(-n // TICK_LABELS)))


def _label_axes(axes: Axes, matrix: SimilarityMatrixOut) -> bool:
    """Label rows and columns; ``True`` if they carry the labels (a small matrix).

    A larger matrix gets every k-th row index and entry id instead: text is what a heatmap
    costs to draw, so it stays short and bounded.
    """
    n_rows, n_columns = len(matrix.rows), len(matrix.columns)
    if max(n_rows, n_columns) <= TICK_LABELS:
        labels = [c.label[:32] for c in matrix.columns]
        axes.set_xticks(range(n_columns), labels, rotation=30, ha="right")
        axes.set_yticks(range(n_rows), [r.label[:32] for r in matrix.rows])
        axes.set_xlabel("knowledge-base entry")
        axes.set_ylabel("target")
        return True
    columns, rows = _every(n_columns), _every(n_rows)
    axes.set_xticks(columns, [str(matrix.columns[j].entry_id) for j in columns], fontsize=8)
    axes.set_yticks(rows, [str(i) for i in rows], fontsize=8)
    axes.set_xlabel("knowledge-base entry (id)")
    axes.set_ylabel("target (row)")
    return False


def _annotate(axes: Axes, values: Any) -> None:
    """Each finite value written in its cell, dark on light cells and light on dark ones."""
    import numpy as np

    finite = values[np.isfinite(values)]
    middle = float(finite.mean()) if finite.size else 0.0
    for (i, j), value in np.ndenumerate(values):
        if np.isfinite(value):
            color = "black" if value > middle else "white"
            axes.text(j, i, f"{value:.3g}", ha="center", va="center", color=color)
