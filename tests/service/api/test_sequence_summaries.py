"""``GET /api/v1/sequences`` rows on both backends: step totals, progress, Eq. 6.1, filters.

Steps are driven through the worker ``PATCH`` endpoint, as a real worker does; the last test
counts the SQL statements of a page, which must not grow with the number of sequences on it.
"""

from __future__ import annotations

from typing import Any

import pytest
from sqlalchemy import event

from tests.service.lists import ids, walk

API = "/api/v1"
SUMMARY_FIELDS = {
    "id", "name", "knowledge_base_id", "method", "status", "created_at", "finished_at",
    "n_tasks", "task_names", "steps_done", "progress", "total_reward_ratio_sum", "current_step",
}  # fmt: skip


def new_task(api: Any, name: str, env_id: str = "CartPole-v1") -> dict[str, Any]:
    response = api.as_user("POST", f"{API}/tasks", json={"name": name, "env_id": env_id})
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


def submit(api: Any, name: str, tasks: list[int], **body: Any) -> dict[str, Any]:
    response = api.as_user("POST", f"{API}/sequences", json={"name": name, "tasks": tasks, **body})
    assert response.status_code == 202, response.text
    created: dict[str, Any] = response.json()
    return created


def rows(api: Any, **params: Any) -> list[dict[str, Any]]:
    response = api.as_user("GET", f"{API}/sequences", params={"limit": 500, **params})
    assert response.status_code == 200, response.text
    assert response.json()["next_cursor"] is None
    items: list[dict[str, Any]] = response.json()["items"]
    return items


def row(api: Any, sequence_id: int) -> dict[str, Any]:
    found = [item for item in rows(api) if item["id"] == sequence_id]
    assert len(found) == 1, found
    assert set(found[0]) == SUMMARY_FIELDS
    return found[0]


def patch(fake_worker: Any, sequence_id: int, position: int, **fields: Any) -> None:
    response = fake_worker.step(sequence_id, position, **fields)
    assert response.status_code == 200, response.text


def names(api: Any, **params: Any) -> list[str]:
    return [item["name"] for item in rows(api, **params)]


def test_a_queued_sequence_has_nothing_done(api: Any, ip_task: dict[str, Any]) -> None:
    cart = new_task(api, "cart")
    created = submit(api, "fresh", [ip_task["id"], cart["id"], ip_task["id"]])
    summary = row(api, created["id"])
    assert summary["name"] == "fresh" and summary["status"] == "queued"
    assert summary["knowledge_base_id"] == created["knowledge_base_id"]
    assert summary["n_tasks"] == 3
    assert summary["task_names"] == ["ip-dense", "cart", "ip-dense"]
    assert summary["steps_done"] == 0
    assert summary["progress"] == 0.0
    assert summary["total_reward_ratio_sum"] is None
    assert summary["current_step"] is None
    detail = api.as_user("GET", f"{API}/sequences/{created['id']}").json()
    assert "task_names" not in detail and "progress" not in detail  # SequenceOut is unchanged


def test_partial_then_all_steps_done(api: Any, fake_worker: Any, ip_task: dict[str, Any]) -> None:
    cart = new_task(api, "cart")
    created = submit(api, "three", [ip_task["id"], cart["id"], cart["id"]])
    sequence_id, job_id = created["id"], created["job_id"]
    fake_worker.start(job_id)
    patch(fake_worker, sequence_id, 0, status="running")
    summary = row(api, sequence_id)
    assert (summary["status"], summary["current_step"], summary["steps_done"]) == ("running", 0, 0)
    assert summary["progress"] == 0.0

    patch(fake_worker, sequence_id, 0, status="succeeded", total_reward_ratio=1.25)
    summary = row(api, sequence_id)
    assert summary["steps_done"] == 1 and summary["current_step"] is None
    assert summary["progress"] == pytest.approx(1 / 3)
    assert summary["total_reward_ratio_sum"] == pytest.approx(1.25)

    patch(fake_worker, sequence_id, 1, status="running", total_reward_ratio=-0.5)
    summary = row(api, sequence_id)
    assert summary["current_step"] == 1
    assert summary["total_reward_ratio_sum"] == pytest.approx(0.75)
    assert summary["progress"] == pytest.approx(1 / 3)

    # a progress the sequence job reports itself wins over the count of steps
    assert fake_worker.heartbeat(job_id, progress=0.6).status_code == 200
    assert row(api, sequence_id)["progress"] == pytest.approx(0.6)

    patch(fake_worker, sequence_id, 1, status="succeeded")
    patch(fake_worker, sequence_id, 2, status="succeeded")  # no Eq. 6.1 (no baseline)
    summary = row(api, sequence_id)
    assert summary["steps_done"] == 3 and summary["current_step"] is None
    assert summary["total_reward_ratio_sum"] == pytest.approx(0.75)
    assert summary["progress"] == pytest.approx(0.6)
    assert summary["finished_at"] is None

    assert fake_worker.succeed(job_id, {}).status_code == 200
    summary = row(api, sequence_id)
    assert summary["status"] == "succeeded" and summary["finished_at"] is not None
    assert summary["progress"] == 1.0
    assert summary["task_names"] == ["ip-dense", "cart", "cart"]


def test_a_cancelled_sequence_keeps_its_finished_steps(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    created = submit(api, "halfway", [ip_task["id"], ip_task["id"]])
    fake_worker.start(created["job_id"])
    patch(fake_worker, created["id"], 0, status="succeeded", total_reward_ratio=0.0)
    patch(fake_worker, created["id"], 1, status="running")
    assert api.as_user("POST", f"{API}/sequences/{created['id']}/cancel").status_code == 202
    summary = row(api, created["id"])
    assert summary["status"] == "cancelled"
    assert (summary["steps_done"], summary["current_step"]) == (1, None)
    assert summary["progress"] == 0.5
    assert summary["total_reward_ratio_sum"] == 0.0  # a known 0 is not "none known"


def test_a_sum_beyond_a_float_is_null_not_an_error(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    created = submit(api, "huge", [ip_task["id"]] * 3)
    fake_worker.start(created["job_id"])
    for position in (0, 1):
        patch(fake_worker, created["id"], position, status="succeeded", total_reward_ratio=1e308)
    summary = row(api, created["id"])  # PostgreSQL refuses a float8 sum that overflows
    assert summary["total_reward_ratio_sum"] is None
    assert summary["steps_done"] == 2
    patch(fake_worker, created["id"], 1, total_reward_ratio=-1e308)
    assert row(api, created["id"])["total_reward_ratio_sum"] == 0.0


def test_name_filter_is_a_case_insensitive_substring_with_literal_wildcards(
    api: Any, ip_task: dict[str, Any], problem: Any
) -> None:
    made = [
        "Alpha run", "alpha-2", "50% off", "50 off", "a_b", "axb", "back\\slash", "slash/y",
    ]  # fmt: skip
    for name in made:
        submit(api, name, [ip_task["id"]])
    assert names(api, name="ALPHA") == ["Alpha run", "alpha-2"]
    assert names(api, name="%") == ["50% off"]
    assert names(api, name="0% ") == ["50% off"]
    assert names(api, name="50%off") == []
    assert names(api, name="_") == ["a_b"]
    assert names(api, name="a_b") == ["a_b"]
    assert names(api, name="\\") == ["back\\slash"]
    assert names(api, name="/") == ["slash/y"]
    assert names(api, name="OFF") == ["50% off", "50 off"]
    assert names(api, name="nothing like it") == []
    assert names(api, name="") == made  # an empty search box filters nothing
    assert names(api) == made
    problem(api.as_user("GET", f"{API}/sequences", params={"name": "n" * 201}), 422, "name")


def test_status_and_name_filters_page_together(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    made = {}
    for name in ("keep-0", "other-0", "Keep-1", "keep-2", "other-1", "KEEP-3", "keep-4"):
        made[name] = submit(api, name, [ip_task["id"]])
    for name in ("Keep-1", "KEEP-3", "other-0"):
        assert api.as_user("POST", f"{API}/sequences/{made[name]['id']}/cancel").status_code == 202
    fake_worker.start(made["keep-4"]["job_id"])

    queued = [made[name]["id"] for name in ("keep-0", "keep-2")]
    cancelled = [made[name]["id"] for name in ("Keep-1", "KEEP-3")]
    assert walk(api, "/sequences", limit=1, status="queued", name="keep") == (queued, 2)
    assert walk(api, "/sequences", limit=1, status="cancelled", name="KEEP") == (cancelled, 2)
    assert walk(api, "/sequences", limit=2, status="cancelled", name="keep") == (cancelled, 1)
    keeps = [made[n]["id"] for n in ("keep-0", "Keep-1", "keep-2", "KEEP-3", "keep-4")]
    assert walk(api, "/sequences", limit=2, name="kEeP") == (keeps, 3)
    assert ids(api, "/sequences", status="running", name="keep") == [made["keep-4"]["id"]]
    assert ids(api, "/sequences", status="running", name="other") == []

    first = api.as_user(
        "GET", f"{API}/sequences", params={"limit": 1, "status": "queued", "name": "keep"}
    ).json()
    assert [item["name"] for item in first["items"]] == ["keep-0"]
    assert first["items"][0]["task_names"] == ["ip-dense"]
    second = api.as_user(
        "GET",
        f"{API}/sequences",
        params={"limit": 1, "status": "queued", "name": "keep", "cursor": first["next_cursor"]},
    ).json()
    assert [item["name"] for item in second["items"]] == ["keep-2"]
    assert second["next_cursor"] is None


def _statements_of(api: Any, params: dict[str, Any]) -> tuple[int, list[dict[str, Any]]]:
    """How many SQL statements one list request runs (token lookups aside), and its items."""
    engine = api.app.state.stores.sequences.ctx.sessions.engine
    statements: list[str] = []

    def record(_conn: Any, _cursor: Any, statement: str, *_args: Any) -> None:
        statements.append(statement)

    event.listen(engine, "before_cursor_execute", record)
    try:
        response = api.as_user("GET", f"{API}/sequences", params=params)
    finally:
        event.remove(engine, "before_cursor_execute", record)
    assert response.status_code == 200, response.text
    counted = [s for s in statements if "api_tokens" not in s]
    items: list[dict[str, Any]] = response.json()["items"]
    return len(counted), items


def test_a_page_costs_the_same_statements_for_2_or_20_sequences(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    cart = new_task(api, "cart")
    created = [submit(api, f"s{i}", [ip_task["id"], cart["id"]]) for i in range(20)]
    for sequence in created[::3]:
        fake_worker.start(sequence["job_id"])
        patch(fake_worker, sequence["id"], 0, status="succeeded", total_reward_ratio=0.5)
        patch(fake_worker, sequence["id"], 1, status="running")
    _statements_of(api, {"limit": 2})  # warm: the token is cached, statements compiled

    small, small_items = _statements_of(api, {"limit": 2})
    large, large_items = _statements_of(api, {"limit": 20})
    assert len(small_items) == 2 and len(large_items) == 20
    assert small == large, (small, large)
    assert large <= 5  # the page, the step totals, the task names, the jobs
    filtered, filtered_items = _statements_of(api, {"limit": 20, "name": "s1", "status": "queued"})
    assert filtered == large
    assert {item["name"] for item in filtered_items} == {
        f"s{i}" for i in (1, 10, 11, 13, 14, 16, 17, 19)
    }
    for item in large_items:
        assert item["n_tasks"] == 2 and item["task_names"] == ["ip-dense", "cart"]
    started = {sequence["id"] for sequence in created[::3]}
    for item in large_items:
        expected = (1, 1, 0.5) if item["id"] in started else (0, None, None)
        assert (item["steps_done"], item["current_step"], item["total_reward_ratio_sum"]) == (
            expected
        )
