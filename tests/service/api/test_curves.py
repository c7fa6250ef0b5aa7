"""``GET /api/v1/curves``: several runs' lines and their mean ± std band, on both backends."""

from __future__ import annotations

import math
import random
from typing import Any

import numpy as np

CURVES = "/api/v1/curves"


def _curves(api: Any, run_ids: list[int], **params: Any) -> dict[str, Any]:
    response = api.as_user("GET", CURVES, params={"run_id": run_ids, **params})
    assert response.status_code == 200, response.text
    body: dict[str, Any] = response.json()
    return body


def _reference_band(
    series: list[tuple[list[int], list[float]]], buckets: int
) -> list[dict[str, float]]:
    """The band computed the plain way: bucket every point, average per run, then across."""
    first = min(s[0][0] for s in series)
    last = max(s[0][-1] for s in series)
    width = max(-(-(last - first + 1) // buckets), 1)
    cells: dict[int, list[tuple[list[int], list[float]]]] = {}
    for steps, values in series:
        per: dict[int, tuple[list[int], list[float]]] = {}
        for step, value in zip(steps, values, strict=True):
            b = (step - first) // width
            per.setdefault(b, ([], []))
            per[b][0].append(step)
            per[b][1].append(value)
        for b, cell in per.items():
            cells.setdefault(b, []).append(cell)
    band = []
    for b in sorted(cells):
        means = [float(np.mean(v)) for _, v in cells[b]]
        steps = [s for st, _ in cells[b] for s in st]
        band.append(
            {
                "step": float(np.mean(steps)),
                "mean": float(np.mean(means)),
                "std": float(np.std(means)),
                "min": min(min(v) for _, v in cells[b]),
                "max": max(max(v) for _, v in cells[b]),
                "n": len(cells[b]),
            }
        )
    return band


def test_band_matches_a_plain_computation_on_differing_step_grids(
    api: Any, fake_worker: Any, running_job: int
) -> None:
    rng = random.Random(3)
    series = []
    run_ids = []
    for seed, (offset, stride, n) in enumerate([(0, 10, 900), (5, 7, 1300), (40, 13, 700)]):
        steps = [offset + stride * i for i in range(n)]
        values = [math.tanh(i / 300) * 100 + rng.gauss(0, 5) for i in range(n)]
        run_id = fake_worker.run(running_job, "transfer", seed)
        fake_worker.metrics(run_id, "episode_return", steps, values)
        series.append((steps, values))
        run_ids.append(run_id)
    body = _curves(api, run_ids, max_points=100, lines=False)
    expected = _reference_band(series, 50)
    assert len(body["band"]) == len(expected)
    for got, want in zip(body["band"], expected, strict=True):
        for key in ("step", "mean", "std", "min", "max"):
            assert math.isclose(got[key], want[key], rel_tol=1e-9, abs_tol=1e-9), (key, got, want)
        assert got["n"] == want["n"]
    assert body["lines"] == []
    assert body["missing"] == []


def test_lines_are_the_single_run_downsampling(
    api: Any, fake_worker: Any, running_job: int
) -> None:
    run_ids = []
    for seed in (0, 1):
        steps = list(range(0, 50_000, 10))
        values = [math.sin(i / 50) + (10.0 if i == 1234 + seed else 0.0) for i in range(5000)]
        run_ids.append(fake_worker.run(running_job, "baseline", seed))
        fake_worker.metrics(run_ids[-1], "episode_return", steps, values)
    body = _curves(api, run_ids, max_points=200)
    for line in body["lines"]:
        single = api.as_user(
            "GET", f"/api/v1/runs/{line['run_id']}/metrics", params={"max_points": 200}
        ).json()
        assert line["points"] == single["points"]
        assert line["downsampled"] is True and line["total_points"] == 5000
        assert max(p["value"] for p in line["points"]) > 8.0  # the spike survives
    assert max(p["max"] for p in body["band"]) > 8.0  # in the band's envelope too
    assert all(p["n"] == 2 for p in body["band"])


def test_missing_series_unknown_runs_and_bounds(
    api: Any, fake_worker: Any, running_job: int
) -> None:
    with_points = fake_worker.run(running_job, "transfer", 0)
    fake_worker.metrics(with_points, "episode_return", [0, 10], [1.0, 2.0])
    without = fake_worker.run(running_job, "transfer", 1)
    body = _curves(api, [with_points, without])
    assert [line["run_id"] for line in body["lines"]] == [with_points]
    assert body["missing"] == [without]
    assert [p["n"] for p in body["band"]] == [1, 1]
    assert _curves(api, [without])["band"] == []

    unknown = api.as_user("GET", CURVES, params={"run_id": [with_points, 99999]})
    assert unknown.status_code == 404
    assert unknown.headers["content-type"].startswith("application/problem+json")
    for params in ({}, {"run_id": list(range(1, 66))}, {"run_id": [1], "max_points": 3}):
        response = api.as_user("GET", CURVES, params=params)
        assert response.status_code == 422, params
    assert api.client.get(CURVES, params={"run_id": [with_points]}).status_code == 401


def test_a_cached_group_is_read_again_when_its_series_grow(
    api: Any, fake_worker: Any, running_job: int
) -> None:
    run_id = fake_worker.run(running_job, "transfer", 0)
    fake_worker.metrics(run_id, "episode_return", [0, 10, 20], [1.0, 2.0, 3.0])
    first = _curves(api, [run_id])
    assert _curves(api, [run_id]) == first
    fake_worker.metrics(run_id, "episode_return", [30], [40.0])
    grown = _curves(api, [run_id])
    assert grown["lines"][0]["total_points"] == 4
    assert grown["band"][-1]["max"] == 40.0
