"""Reading runs and their learning curves: filters, metric keys, upserts, bounded reads."""

from __future__ import annotations

import math
from typing import Any

from service.downsample import minmax

RUNS = "/api/v1/runs"


def _curve(n: int) -> tuple[list[int], list[float]]:
    """A noisy learning curve with a sharp drop, so downsampling has something to keep."""
    steps = [1000 * i for i in range(n)]
    values = [
        200 * (1 - math.exp(-i / 800)) + 15 * math.sin(i / 7) - (150 if i == n // 3 else 0)
        for i in range(n)
    ]
    return steps, values


def _series(api: Any, run_id: int, **params: Any) -> dict[str, Any]:
    response = api.as_user("GET", f"{RUNS}/{run_id}/metrics", params=params)
    assert response.status_code == 200, response.text
    body: dict[str, Any] = response.json()
    return body


# ---- runs -----------------------------------------------------------------------------------


def test_runs_are_listed_by_job_and_by_sequence(
    api: Any, fake_worker: Any, running_job: int, ip_task: dict[str, Any]
) -> None:
    sequence = api.as_user(
        "POST", "/api/v1/sequences", json={"name": "s", "tasks": [ip_task["id"]]}
    ).json()
    fake_worker.start(sequence["job_id"])
    train_runs = {fake_worker.run(running_job, "train", seed) for seed in (0, 1)}
    sequence_run = fake_worker.run(sequence["job_id"], "transfer", 0)

    by_job = api.as_user("GET", RUNS, params={"job_id": running_job}).json()
    assert {r["id"] for r in by_job["items"]} == train_runs
    assert all(r["job_id"] == running_job for r in by_job["items"])
    by_sequence = api.as_user("GET", RUNS, params={"sequence_id": sequence["id"]}).json()
    assert [r["id"] for r in by_sequence["items"]] == [sequence_run]
    everything = api.as_user("GET", RUNS).json()
    assert {r["id"] for r in everything["items"]} == {*train_runs, sequence_run}
    assert api.as_user("GET", RUNS, params={"job_id": 987654}).json()["items"] == []


def test_runs_are_paginated(api: Any, fake_worker: Any, running_job: int) -> None:
    ids = [fake_worker.run(running_job, "train", seed) for seed in range(3)]
    first = api.as_user("GET", RUNS, params={"limit": 2}).json()
    assert [r["id"] for r in first["items"]] == ids[:2]
    assert first["next_cursor"]
    second = api.as_user("GET", RUNS, params={"limit": 2, "cursor": first["next_cursor"]}).json()
    assert [r["id"] for r in second["items"]] == ids[2:]
    assert second["next_cursor"] is None


def test_a_run_lists_its_metric_keys(api: Any, fake_worker: Any, running_job: int) -> None:
    response = api.as_worker(
        "POST",
        "/api/v1/worker/runs",
        json={
            "job_id": running_job,
            "name": "baseline",
            "seed": 7,
            "config": {"gamma": 0.99},
            "info": {"git": "abc123"},
        },
    )
    run_id = response.json()["id"]
    assert api.as_user("GET", f"{RUNS}/{run_id}").json()["metric_keys"] == []
    fake_worker.metrics(run_id, "episode_return", [0], [1.0])
    fake_worker.metrics(run_id, "actor_loss", [0], [0.5])
    run = api.as_user("GET", f"{RUNS}/{run_id}").json()
    assert run["metric_keys"] == ["actor_loss", "episode_return"]
    assert (run["job_id"], run["name"], run["seed"]) == (running_job, "baseline", 7)
    assert run["config"] == {"gamma": 0.99}
    assert run["info"] == {"git": "abc123"}


def test_an_unknown_run_is_404(api: Any, problem: Any) -> None:
    problem(api.as_user("GET", f"{RUNS}/987654"), 404)
    problem(api.as_user("GET", f"{RUNS}/987654/metrics"), 404)


# ---- points ---------------------------------------------------------------------------------


def test_points_come_back_in_step_order(api: Any, fake_worker: Any, run_id: int) -> None:
    fake_worker.metrics(run_id, "episode_return", [500, 600, 700], [5.0, 6.0, 7.0])
    fake_worker.metrics(run_id, "episode_return", [200, 0, 100], [2.0, 0.0, 1.0])
    series = _series(api, run_id)  # episode_return is the default key
    assert series["key"] == "episode_return"
    assert series["run_id"] == run_id
    assert series["total_points"] == 6
    assert series["downsampled"] is False
    assert series["points"] == [
        {"step": s, "value": v}
        for s, v in [(0, 0.0), (100, 1.0), (200, 2.0), (500, 5.0), (600, 6.0), (700, 7.0)]
    ]


def test_a_reposted_batch_stores_each_point_once(api: Any, fake_worker: Any, run_id: int) -> None:
    steps, values = _curve(1500)
    for _ in range(2):
        assert fake_worker.metrics(run_id, "episode_return", steps, values).status_code == 200
    assert _series(api, run_id)["total_points"] == 1500
    assert api.app.state.stores.runs.count_points(run_id) == 1500


def test_a_reposted_step_replaces_its_value(api: Any, fake_worker: Any, run_id: int) -> None:
    fake_worker.metrics(run_id, "episode_return", [0, 10, 20], [1.0, 2.0, 3.0])
    fake_worker.metrics(run_id, "episode_return", [10, 30], [-2.5, 4.0])
    points = _series(api, run_id)["points"]
    assert [(p["step"], p["value"]) for p in points] == [(0, 1.0), (10, -2.5), (20, 3.0), (30, 4.0)]


def test_keys_are_separate_series(api: Any, fake_worker: Any, run_id: int) -> None:
    fake_worker.metrics(run_id, "episode_return", [0, 1], [1.0, 2.0])
    fake_worker.metrics(run_id, "critic_loss", [0], [9.0])
    assert _series(api, run_id, key="critic_loss")["points"] == [{"step": 0, "value": 9.0}]
    assert _series(api, run_id)["total_points"] == 2


def test_an_unknown_key_is_404(api: Any, fake_worker: Any, run_id: int, problem: Any) -> None:
    fake_worker.metrics(run_id, "episode_return", [0], [1.0])
    problem(api.as_user("GET", f"{RUNS}/{run_id}/metrics", params={"key": "nope"}), 404)


# ---- downsampling ---------------------------------------------------------------------------


def test_max_points_downsamples_deterministically(api: Any, fake_worker: Any, run_id: int) -> None:
    steps, values = _curve(5000)
    assert fake_worker.metrics(run_id, "episode_return", steps, values).status_code == 200
    first = _series(api, run_id, max_points=200)
    assert first["downsampled"] is True
    assert first["total_points"] == 5000
    assert first["next_cursor"] is None
    points = first["points"]
    assert len(points) == 200  # 99 buckets of ~50 points: a minimum and a maximum each
    assert points[0] == {"step": steps[0], "value": values[0]}
    assert points[-1] == {"step": steps[-1], "value": values[-1]}
    kept_steps = [p["step"] for p in points]
    assert kept_steps == sorted(set(kept_steps))
    original = dict(zip(steps, values, strict=True))
    assert all(original[p["step"]] == p["value"] for p in points)
    # the sharp drop and the extremes survive, and the choice is service.downsample's
    assert steps[5000 // 3] in kept_steps
    assert min(p["value"] for p in points) == min(values)
    assert max(p["value"] for p in points) == max(values)
    assert kept_steps == [steps[i] for i in minmax(steps, values, 200)]

    for _ in range(2):
        assert _series(api, run_id, max_points=200) == first


def test_downsampling_keeps_each_buckets_extremes_with_uneven_steps(
    api: Any, fake_worker: Any, run_id: int
) -> None:
    steps = [0, 1, 2, 3, 10, 11, 500, 501, 502, 900, 7000, 7001, 7003, 7004, 10_000]
    values = [5.0, -1.0, 3.0, 3.0, 8.0, 8.0, 0.0, 2.0, 0.0, 4.0, 9.0, -9.0, 1.0, 1.0, 2.0]
    fake_worker.metrics(run_id, "episode_return", steps, values)
    for max_points in (2, 3, 4, 5, 6, 9, 14):
        series = _series(api, run_id, max_points=max_points)
        assert series["downsampled"] is True
        assert len(series["points"]) <= max_points
        expected = [
            {"step": steps[i], "value": values[i]} for i in minmax(steps, values, max_points)
        ]
        assert series["points"] == expected, max_points


def test_max_points_above_the_total_returns_every_point(
    api: Any, fake_worker: Any, run_id: int
) -> None:
    steps, values = _curve(50)
    fake_worker.metrics(run_id, "episode_return", steps, values)
    series = _series(api, run_id, max_points=50)
    assert series["downsampled"] is False
    assert [p["step"] for p in series["points"]] == steps
    assert len(_series(api, run_id, max_points=1000)["points"]) == 50


def test_max_points_two_keeps_the_first_and_the_last(
    api: Any, fake_worker: Any, run_id: int
) -> None:
    steps, values = _curve(50)
    fake_worker.metrics(run_id, "episode_return", steps, values)
    series = _series(api, run_id, max_points=2)
    assert series["downsampled"] is True
    assert series["points"] == [
        {"step": steps[0], "value": values[0]},
        {"step": steps[-1], "value": values[-1]},
    ]


def test_max_points_below_two_is_rejected(
    api: Any, fake_worker: Any, run_id: int, problem: Any
) -> None:
    fake_worker.metrics(run_id, "episode_return", [0, 1, 2], [1.0, 2.0, 3.0])
    for max_points in (1, 0, -5, "many"):
        response = api.as_user("GET", f"{RUNS}/{run_id}/metrics", params={"max_points": max_points})
        problem(response, 422, "max_points")


# ---- raw pages ------------------------------------------------------------------------------


def test_raw_points_are_paged_by_step(api: Any, fake_worker: Any, run_id: int) -> None:
    steps, values = _curve(25)
    fake_worker.metrics(run_id, "episode_return", steps, values)
    seen: list[int] = []
    cursor = None
    for _ in range(10):
        params: dict[str, Any] = {"limit": 10, **({"cursor": cursor} if cursor else {})}
        page = _series(api, run_id, **params)
        assert page["total_points"] == 25
        assert page["downsampled"] is False
        seen.extend(p["step"] for p in page["points"])
        cursor = page["next_cursor"]
        if cursor is None:
            break
        assert len(page["points"]) == 10
    assert seen == steps


def test_a_page_follows_points_written_after_it(api: Any, fake_worker: Any, run_id: int) -> None:
    fake_worker.metrics(run_id, "episode_return", [0, 10, 20], [1.0, 2.0, 3.0])
    page = _series(api, run_id, limit=2)
    assert [p["step"] for p in page["points"]] == [0, 10]
    fake_worker.metrics(run_id, "episode_return", [5, 30], [9.0, 4.0])  # 5 lands behind it
    rest = _series(api, run_id, limit=2, cursor=page["next_cursor"])
    assert [p["step"] for p in rest["points"]] == [20, 30]
    assert rest["next_cursor"] is None


def test_an_unbounded_read_is_capped(api: Any, fake_worker: Any, run_id: int) -> None:
    from service.store.runs import MAX_POINTS

    steps, values = _curve(MAX_POINTS + 5)
    fake_worker.metrics(run_id, "episode_return", steps, values)
    page = _series(api, run_id)
    assert len(page["points"]) == MAX_POINTS
    assert page["total_points"] == MAX_POINTS + 5
    assert page["next_cursor"]
    rest = _series(api, run_id, cursor=page["next_cursor"])
    assert [p["step"] for p in rest["points"]] == steps[MAX_POINTS:]
    assert rest["next_cursor"] is None


def test_read_limits_are_refused_beyond_the_caps(
    api: Any, fake_worker: Any, run_id: int, problem: Any
) -> None:
    from service.store.runs import MAX_POINTS

    fake_worker.metrics(run_id, "episode_return", [0, 1, 2], [1.0, 2.0, 3.0])
    url = f"{RUNS}/{run_id}/metrics"
    problem(api.as_user("GET", url, params={"max_points": MAX_POINTS + 1}), 422, "max_points")
    problem(api.as_user("GET", url, params={"limit": MAX_POINTS + 1}), 422, "limit")
    problem(api.as_user("GET", url, params={"limit": 0}), 422, "limit")
    problem(api.as_user("GET", url, params={"max_points": 10, "limit": 5}), 422, "limit")
    cursor = _series(api, run_id, limit=1)["next_cursor"]
    problem(api.as_user("GET", url, params={"max_points": 10, "cursor": cursor}), 422, "cursor")
    for bad in ("nonsense", "eyJhZnRlciI6IDF9", "eyJhZnRlcl9zdGVwIjotMX0"):  # list cursor, -1
        problem(api.as_user("GET", url, params={"cursor": bad}), 422, "cursor")


def test_the_caps_are_in_the_openapi_document(api: Any) -> None:
    from service.store.runs import MAX_POINTS

    operation = api.client.get("/openapi.json").json()["paths"]["/api/v1/runs/{run_id}/metrics"]
    parameters = {p["name"]: p for p in operation["get"]["parameters"]}
    for name in ("max_points", "limit"):
        assert parameters[name]["schema"]["anyOf"][0]["maximum"] == MAX_POINTS
    assert f"{MAX_POINTS:,}" in operation["get"]["description"]
