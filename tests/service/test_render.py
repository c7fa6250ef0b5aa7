"""``service.render``: bounded heatmaps, the size cap, the representation cache, threads."""

from __future__ import annotations

import struct
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime

import pytest

from service import render
from service.errors import InvalidInput
from service.schemas.similarity import MatrixColumnOut, MatrixRowOut, SimilarityMatrixOut


def _matrix(rows: int, columns: int, matrix_id: int = 1) -> SimilarityMatrixOut:
    now = datetime.now(UTC)
    return SimilarityMatrixOut(
        id=matrix_id,
        name=f"{rows}x{columns}",
        sequence_id=None,
        job_id=None,
        rows=[
            MatrixRowOut(label=f"step {i}: InvertedPendulum-v5", task_id=None) for i in range(rows)
        ],
        columns=[
            MatrixColumnOut(label=f"entry {j + 1}: InvertedPendulum-v5", entry_id=j + 1)
            for j in range(columns)
        ],
        values=[
            [None if j > i else ((i * 7 + j) % 10) / 10 for j in range(columns)]
            for i in range(rows)
        ],
        details=[[None] * columns for _ in range(rows)],
        warnings=[],
        created_at=now,
        updated_at=now,
    )


def _size(png: bytes) -> tuple[int, int]:
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    width, height = struct.unpack(">II", png[16:24])  # IHDR
    return width, height


@pytest.mark.parametrize(("rows", "columns"), [(0, 0), (1, 1), (6, 6), (25, 30), (200, 200)])
def test_heatmaps_have_a_bounded_size(rows: int, columns: int) -> None:
    width, height = _size(render.matrix_png(_matrix(rows, columns)))
    assert width <= 1200 and height <= 900


def test_a_large_heatmap_is_cheap() -> None:
    render.matrix_png(_matrix(2, 2))  # matplotlib's first import and font cache
    started = time.perf_counter()
    render.matrix_png(_matrix(60, 60))
    assert time.perf_counter() - started < 5  # ~0.2 s; it took 12.7 s with a text per cell


def test_the_size_cap_is_inclusive() -> None:
    side = render.MAX_PNG_SIDE
    render.check_png_size(_matrix(side, side), "format")
    for rows, columns in ((side + 1, 1), (1, side + 1)):
        with pytest.raises(InvalidInput) as refused:
            render.check_png_size(_matrix(rows, columns), "Accept")
        assert refused.value.field == "Accept"
        assert "?format=json" in refused.value.message


def test_threads_draw_one_at_a_time_and_get_the_same_bytes() -> None:
    matrices = [_matrix(n, n) for n in (2, 25)] * 3
    alone = [render.matrix_png(m) for m in matrices[:2]]
    with ThreadPoolExecutor(max_workers=6) as pool:
        together = list(pool.map(render.matrix_png, matrices))
    assert together == alone * 3


def test_representations_are_encoded_once_per_version() -> None:
    matrix = _matrix(4, 4, matrix_id=901)
    first = render.represent(matrix, render.JSON, "format")
    assert first.body is not None and first.body == matrix.model_dump_json().encode()
    assert render.represent(matrix, render.JSON, "format").body is first.body  # cached
    newer = matrix.model_copy(update={"updated_at": datetime.now(UTC), "name": "renamed"})
    assert render.represent(newer, render.JSON, "format").etag != first.etag


def test_a_heatmap_is_drawn_once_and_its_etag_follows_what_it_shows() -> None:
    matrix = _matrix(3, 3, matrix_id=902)
    undrawn = render.represent(matrix, render.PNG, "format")
    assert undrawn.body is None
    drawn = render.draw(undrawn)
    assert drawn.body is not None and drawn.etag == undrawn.etag
    assert render.represent(matrix, render.PNG, "format").body is drawn.body
    later = matrix.model_copy(update={"updated_at": datetime.now(UTC), "warnings": ["x"]})
    assert render.represent(later, render.PNG, "format").etag == drawn.etag  # same picture
    changed = later.model_copy(update={"values": [[0.5] * 3] * 3})
    assert render.represent(changed, render.PNG, "format").etag != drawn.etag


def test_the_cache_keeps_the_most_recent_within_its_bytes() -> None:
    cache = render._Cache(max_bytes=10)
    now = datetime.now(UTC)
    for i in range(4):
        cache.put((i, now, "x"), f'"{i}"', b"1234")
    assert cache.get((0, now, "x")) is None and cache.get((1, now, "x")) is None
    assert cache.get((3, now, "x")) == ('"3"', b"1234")
    cache.put((9, now, "x"), '"9"', b"x" * 11)  # bigger than the whole cache: not kept
    assert cache.get((9, now, "x")) is None
