"""``/livez``, ``/readyz`` and the Prometheus ``/metrics`` (none of them needs a token)."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families


def _scrape(api: Any) -> dict[str, list[tuple[dict[str, str], float]]]:
    """``/metrics`` as ``{sample name: [(labels, value), ...]}``."""
    response = api.client.get("/metrics")
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/plain")
    samples: dict[str, list[tuple[dict[str, str], float]]] = {}
    for family in text_string_to_metric_families(response.text):
        for sample in family.samples:
            samples.setdefault(sample.name, []).append((dict(sample.labels), sample.value))
    return samples


def _value(
    samples: dict[str, list[tuple[dict[str, str], float]]], name: str, **labels: str
) -> float:
    matches = [
        v for got, v in samples.get(name, []) if all(got.get(k) == x for k, x in labels.items())
    ]
    assert len(matches) == 1, (name, labels, samples.get(name))
    return matches[0]


def _new_task(api: Any, name: str) -> dict[str, Any]:
    response = api.as_user(
        "POST", "/api/v1/tasks", json={"name": name, "env_id": "InvertedPendulum-v5"}
    )
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


# ---- liveness and readiness -----------------------------------------------------------------


def test_livez_needs_no_token(api: Any) -> None:
    response = api.client.get("/livez")
    assert response.status_code == 200
    assert response.json() == {"status": "ok"}


def test_readyz_reports_database_and_broker(api: Any) -> None:
    response = api.client.get("/readyz")
    assert response.status_code == 200, response.text
    assert response.json() == {"status": "ready", "database": "ok", "broker": "ok"}


@pytest.fixture
def offline_broker(api_with: Any) -> Any:
    """An app whose broker cannot be reached."""
    return api_with(broker_url="redis://127.0.0.1:1/0").client


def test_readyz_is_503_naming_an_unreachable_broker(
    offline_broker: TestClient, problem: Any
) -> None:
    response = offline_broker.get("/readyz")
    body = problem(response, 503)
    assert "broker" in body["detail"]
    assert "database" not in body["detail"]
    assert offline_broker.get("/livez").status_code == 200


# ---- /metrics -------------------------------------------------------------------------------


def test_requests_are_counted_by_route_template(api: Any, ip_task: dict[str, Any]) -> None:
    job_id = ip_task["probe_job_id"]
    for _ in range(3):
        assert api.as_user("GET", f"/api/v1/jobs/{job_id}").status_code == 200
    assert api.as_user("GET", "/api/v1/jobs/987654").status_code == 404
    samples = _scrape(api)
    route = "/api/v1/jobs/{job_id}"
    ok = _value(samples, "simknot_http_requests_total", method="GET", route=route, status="200")
    missing = _value(
        samples, "simknot_http_requests_total", method="GET", route=route, status="404"
    )
    assert (ok, missing) == (3, 1)
    created = _value(
        samples, "simknot_http_requests_total", method="POST", route="/api/v1/tasks", status="201"
    )
    assert created == 1
    routes = {labels["route"] for labels, _ in samples["simknot_http_requests_total"]}
    assert not any("987654" in r or str(job_id) in r.split("/") for r in routes), routes


def test_request_latencies_are_histograms(api: Any, ip_task: dict[str, Any]) -> None:
    for _ in range(2):
        api.as_user("GET", f"/api/v1/jobs/{ip_task['probe_job_id']}")
    samples = _scrape(api)
    labels = {"method": "GET", "route": "/api/v1/jobs/{job_id}"}
    buckets = [
        (got["le"], value)
        for got, value in samples["simknot_http_request_duration_seconds_bucket"]
        if got["method"] == "GET" and got["route"] == labels["route"]
    ]
    assert len(buckets) >= 5
    assert ("+Inf", 2) in buckets
    counts = [value for _, value in buckets]
    assert counts == sorted(counts)  # cumulative
    assert _value(samples, "simknot_http_request_duration_seconds_count", **labels) == 2
    assert _value(samples, "simknot_http_request_duration_seconds_sum", **labels) > 0


def test_jobs_are_gauged_by_status_and_queue(api: Any, fake_worker: Any) -> None:
    tasks = [_new_task(api, f"t{i}") for i in range(3)]
    fake_worker.start(tasks[0]["probe_job_id"])
    train = api.as_user("POST", "/api/v1/jobs", json={"kind": "train", "task_id": tasks[1]["id"]})
    assert train.status_code == 202, train.text
    cancelled = api.as_user("POST", f"/api/v1/jobs/{tasks[2]['probe_job_id']}/cancel")
    assert cancelled.status_code == 202
    samples = _scrape(api)
    assert _value(samples, "simknot_jobs", status="queued") == 2
    assert _value(samples, "simknot_jobs", status="running") == 1
    assert _value(samples, "simknot_jobs", status="cancelled") == 1
    assert _value(samples, "simknot_jobs", status="succeeded") == 0
    assert _value(samples, "simknot_jobs", status="failed") == 0
    assert _value(samples, "simknot_queue_depth", queue="probe") == 1
    assert _value(samples, "simknot_queue_depth", queue="train") == 1

    assert fake_worker.probe(tasks[1]["probe_job_id"]).status_code == 200
    samples = _scrape(api)
    assert _value(samples, "simknot_jobs", status="succeeded") == 1
    assert _value(samples, "simknot_jobs", status="queued") == 1
    depths = dict((labels["queue"], v) for labels, v in samples.get("simknot_queue_depth", []))
    assert depths.get("probe", 0) == 0


def test_metrics_needs_no_token_and_ignores_a_bad_one(api: Any) -> None:
    response = api.client.get("/metrics", headers={"Authorization": "Bearer nonsense"})
    assert response.status_code == 200
    assert "simknot_jobs" in response.text
