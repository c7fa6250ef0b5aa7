"""``/api/v1/knowledge-bases`` and their entries over HTTP on both backends."""

from typing import Any

from tests.service.lists import ids, walk

API = "/api/v1"


def new_kb(api: Any, name: str = "kb", **fields: Any) -> dict[str, Any]:
    response = api.as_user("POST", f"{API}/knowledge-bases", json={"name": name, **fields})
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


def add_entry(fake_worker: Any, kb_id: int, task_id: int, key: str, **fields: Any) -> dict:
    response = fake_worker.entry(kb_id, task_id, key, **fields)
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


def test_create_get_and_list(api: Any, problem: Any) -> None:
    response = api.as_user(
        "POST", f"{API}/knowledge-bases", json={"name": "pendulums", "description": "IP family"}
    )
    assert response.status_code == 201, response.text
    kb = response.json()
    assert response.headers["location"] == f"{API}/knowledge-bases/{kb['id']}"
    assert kb["name"] == "pendulums"
    assert kb["description"] == "IP family"
    assert kb["n_entries"] == 0
    assert kb["created_at"]
    other = new_kb(api, "other")
    assert other["description"] == ""

    got = api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}")
    assert got.status_code == 200
    assert got.json() == kb
    assert ids(api, "/knowledge-bases") == [kb["id"], other["id"]]
    entries = api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}/entries").json()
    assert entries == {"items": [], "next_cursor": None}
    problem(api.as_user("GET", f"{API}/knowledge-bases/9999"), 404)


def test_bad_knowledge_base_is_422_and_changes_nothing(api: Any, problem: Any) -> None:
    new_kb(api, "existing")
    before = ids(api, "/knowledge-bases")
    cases = [
        ({}, "name"),
        ({"name": ""}, "name"),
        ({"name": "n" * 201}, "name"),
        ({"name": 5}, "name"),
        ({"name": "kb", "description": ["x"]}, "description"),
        ({"name": "kb", "owner": "me"}, "owner"),
    ]
    for body, field in cases:
        problem(api.as_user("POST", f"{API}/knowledge-bases", json=body), 422, field)
        assert ids(api, "/knowledge-bases") == before, body


def test_entries_list_and_get(api: Any, fake_worker: Any, ip_task: dict, problem: Any) -> None:
    kb = new_kb(api)
    other_kb = new_kb(api, "other")
    first = add_entry(fake_worker, kb["id"], ip_task["id"], "e-1", final_return=812.5)
    second = add_entry(
        fake_worker, kb["id"], ip_task["id"], "e-2", n_transitions=5000, final_return=None
    )
    elsewhere = add_entry(fake_worker, other_kb["id"], ip_task["id"], "e-3")

    page = api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}/entries").json()
    assert page["next_cursor"] is None
    assert [e["id"] for e in page["items"]] == [first["id"], second["id"]]
    listed = page["items"][0]
    assert listed["task_id"] == ip_task["id"]
    assert listed["knowledge_base_id"] == kb["id"]
    assert listed["n_transitions"] == 1000
    assert listed["final_return"] == 812.5
    assert listed["created_at"]
    assert page["items"][1]["n_transitions"] == 5000
    assert page["items"][1]["final_return"] is None
    assert api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}").json()["n_entries"] == 2
    assert api.as_user("GET", f"{API}/knowledge-bases/{other_kb['id']}").json()["n_entries"] == 1

    got = api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}/entries/{first['id']}")
    assert got.status_code == 200
    assert got.json() == listed

    problem(api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}/entries/{elsewhere['id']}"), 404)
    problem(api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}/entries/9999"), 404)
    problem(api.as_user("GET", f"{API}/knowledge-bases/9999/entries"), 404)
    problem(api.as_user("GET", f"{API}/knowledge-bases/9999/entries/{first['id']}"), 404)


def test_worker_entry_needs_a_key_and_replays(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    kb = new_kb(api)
    url = f"{API}/worker/knowledge-bases/{kb['id']}/entries"
    body = {"task_id": ip_task["id"], "n_transitions": 10}
    problem(api.as_worker("POST", url, json=body), 422, "Idempotency-Key")
    first = add_entry(fake_worker, kb["id"], ip_task["id"], "same")
    again = fake_worker.entry(kb["id"], ip_task["id"], "same")
    assert again.status_code == 201
    assert again.headers["idempotent-replayed"] == "true"
    assert again.json()["id"] == first["id"]
    problem(fake_worker.entry(kb["id"], 9999, "missing-task"), 422, "task_id")
    assert ids(api, f"/knowledge-bases/{kb['id']}/entries") == [first["id"]]


def test_delete_entry(api: Any, fake_worker: Any, ip_task: dict, problem: Any) -> None:
    kb = new_kb(api)
    other_kb = new_kb(api, "other")
    keep = add_entry(fake_worker, kb["id"], ip_task["id"], "keep")
    gone = add_entry(fake_worker, kb["id"], ip_task["id"], "gone")

    problem(
        api.as_user("DELETE", f"{API}/knowledge-bases/{other_kb['id']}/entries/{gone['id']}"), 404
    )
    response = api.as_user("DELETE", f"{API}/knowledge-bases/{kb['id']}/entries/{gone['id']}")
    assert response.status_code == 204
    assert response.content == b""
    problem(api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}/entries/{gone['id']}"), 404)
    problem(api.as_user("DELETE", f"{API}/knowledge-bases/{kb['id']}/entries/{gone['id']}"), 404)
    assert ids(api, f"/knowledge-bases/{kb['id']}/entries") == [keep["id"]]
    assert api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}").json()["n_entries"] == 1


def test_delete_entry_while_a_sequence_uses_the_kb_is_409(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    kb = new_kb(api)
    entry = add_entry(fake_worker, kb["id"], ip_task["id"], "e")
    created = api.as_user(
        "POST",
        f"{API}/sequences",
        json={"name": "s", "knowledge_base_id": kb["id"], "tasks": [ip_task["id"]]},
    )
    assert created.status_code == 202, created.text
    sequence = created.json()
    url = f"{API}/knowledge-bases/{kb['id']}/entries/{entry['id']}"

    problem(api.as_user("DELETE", url), 409)  # queued
    fake_worker.start(sequence["job_id"])
    problem(api.as_user("DELETE", url), 409)  # running
    assert api.as_user("GET", url).status_code == 200

    assert api.as_user("POST", f"{API}/sequences/{sequence['id']}/cancel").status_code == 202
    assert api.as_user("DELETE", url).status_code == 204
    assert ids(api, f"/knowledge-bases/{kb['id']}/entries") == []


def test_delete_knowledge_base(api: Any, fake_worker: Any, ip_task: dict, problem: Any) -> None:
    empty = new_kb(api, "empty")
    full = new_kb(api, "full")
    keep = new_kb(api, "keep")
    entry = add_entry(fake_worker, full["id"], ip_task["id"], "e")

    for kb in (empty, full):
        response = api.as_user("DELETE", f"{API}/knowledge-bases/{kb['id']}")
        assert response.status_code == 204
        problem(api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}"), 404)
        problem(api.as_user("DELETE", f"{API}/knowledge-bases/{kb['id']}"), 404)
    problem(api.as_user("GET", f"{API}/knowledge-bases/{full['id']}/entries/{entry['id']}"), 404)
    assert ids(api, "/knowledge-bases") == [keep["id"]]
    # the entry's task is free again: nothing refers to it any more
    assert api.as_user("DELETE", f"{API}/tasks/{ip_task['id']}").status_code == 204


def test_delete_knowledge_base_of_a_sequence_is_409(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    kb = new_kb(api)
    created = api.as_user(
        "POST",
        f"{API}/sequences",
        json={"name": "s", "knowledge_base_id": kb["id"], "tasks": [ip_task["id"]]},
    )
    sequence = created.json()
    problem(api.as_user("DELETE", f"{API}/knowledge-bases/{kb['id']}"), 409)
    assert api.as_user("POST", f"{API}/sequences/{sequence['id']}/cancel").status_code == 202
    problem(api.as_user("DELETE", f"{API}/knowledge-bases/{kb['id']}"), 409)
    assert api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}").status_code == 200

    assert api.as_user("DELETE", f"{API}/sequences/{sequence['id']}").status_code == 204
    assert api.as_user("DELETE", f"{API}/knowledge-bases/{kb['id']}").status_code == 204


def test_idempotency_key_on_knowledge_base_create(api: Any, problem: Any) -> None:
    headers = {"Idempotency-Key": "kb-key"}
    first = api.as_user("POST", f"{API}/knowledge-bases", json={"name": "a"}, headers=headers)
    assert first.status_code == 201
    assert "idempotent-replayed" not in first.headers
    again = api.as_user("POST", f"{API}/knowledge-bases", json={"name": "a"}, headers=headers)
    assert again.status_code == 201
    assert again.headers["idempotent-replayed"] == "true"
    assert again.json() == first.json()
    assert ids(api, "/knowledge-bases") == [first.json()["id"]]

    different = api.as_user("POST", f"{API}/knowledge-bases", json={"name": "b"}, headers=headers)
    problem(different, 422, "Idempotency-Key")
    # the same key on another kind of resource is a different request too
    task = {"name": "a", "env_id": "CartPole-v1"}
    problem(api.as_user("POST", f"{API}/tasks", json=task, headers=headers), 422, "Idempotency-Key")
    assert ids(api, "/knowledge-bases") == [first.json()["id"]]
    assert ids(api, "/tasks") == []


def test_knowledge_base_pagination_and_default_limit(api: Any, problem: Any) -> None:
    created = [new_kb(api, f"kb-{i}")["id"] for i in range(51)]

    default = api.as_user("GET", f"{API}/knowledge-bases").json()
    assert [kb["id"] for kb in default["items"]] == created[:50]
    assert default["next_cursor"] is not None
    rest = api.as_user(
        "GET", f"{API}/knowledge-bases", params={"cursor": default["next_cursor"]}
    ).json()
    assert [kb["id"] for kb in rest["items"]] == created[50:]
    assert rest["next_cursor"] is None

    seen, pages = walk(api, "/knowledge-bases", limit=7)
    assert seen == created
    assert pages == 8
    seen, pages = walk(api, "/knowledge-bases", limit=51)
    assert (seen, pages) == (created, 1)

    problem(api.as_user("GET", f"{API}/knowledge-bases", params={"limit": 0}), 422, "limit")
    problem(api.as_user("GET", f"{API}/knowledge-bases", params={"limit": 501}), 422, "limit")
    problem(api.as_user("GET", f"{API}/knowledge-bases", params={"cursor": "%%%"}), 422, "cursor")


def test_entries_pagination(api: Any, fake_worker: Any, ip_task: dict, problem: Any) -> None:
    kb = new_kb(api)
    other = new_kb(api, "other")
    created = []
    for i in range(6):
        created.append(add_entry(fake_worker, kb["id"], ip_task["id"], f"e-{i}")["id"])
        add_entry(fake_worker, other["id"], ip_task["id"], f"other-{i}")

    url = f"/knowledge-bases/{kb['id']}/entries"
    seen, pages = walk(api, url, limit=3)
    assert (seen, pages) == (created, 2)
    seen, pages = walk(api, url, limit=4)
    assert (seen, pages) == (created, 2)
    seen, pages = walk(api, url, limit=1)
    assert (seen, pages) == (created, 6)

    problem(api.as_user("GET", f"{API}{url}", params={"limit": 0}), 422, "limit")
    problem(api.as_user("GET", f"{API}{url}", params={"limit": 501}), 422, "limit")
    problem(api.as_user("GET", f"{API}{url}", params={"cursor": "not-a-cursor"}), 422, "cursor")


def _stored_artifact(api: Any, key: str, content: bytes) -> int:
    registered = api.as_worker(
        "POST",
        f"{API}/worker/artifacts",
        json={"kind": "dataset", "filename": f"{key}.npz"},
        headers={"Idempotency-Key": key},
    )
    assert registered.status_code == 201, registered.text
    artifact_id: int = registered.json()["id"]
    uploaded = api.as_worker(
        "PUT", f"{API}/worker/artifacts/{artifact_id}/content", content=content
    )
    assert uploaded.status_code in (200, 201), uploaded.text
    return artifact_id


def test_a_knowledge_base_reports_its_disk_and_memory_use(
    api: Any, fake_worker: Any, ip_task: dict
) -> None:
    kb, other = new_kb(api), new_kb(api, "other")
    dataset, bundle = _stored_artifact(api, "d", b"x" * 700), _stored_artifact(api, "b", b"y" * 300)
    storage = {"n_stored": 400, "subsample": None, "memory_bytes": 5_000, "disk_bytes": 1_000}
    add_entry(
        fake_worker, kb["id"], ip_task["id"], "e-1", n_transitions=400, dataset_artifact_id=dataset,
        metadata={"storage": storage, "bundle_artifact_id": bundle},
    )  # fmt: skip
    subsampled = {**storage, "n_stored": 200, "memory_bytes": 2_500}
    add_entry(
        fake_worker, kb["id"], ip_task["id"], "e-2", n_transitions=900,
        metadata={"storage": {**subsampled, "subsample": {"rule": "reward-stratified"}}},
    )  # fmt: skip
    add_entry(fake_worker, kb["id"], ip_task["id"], "e-3", n_transitions=50)  # an older worker's
    got = api.as_user("GET", f"{API}/knowledge-bases/{kb['id']}").json()
    assert got["n_entries"] == 3
    assert got["n_stored_transitions"] == 400 + 200 + 50
    assert got["disk_bytes"] == 1_000  # the two stored artifacts
    assert got["memory_bytes"] == 7_500
    listed = {k["id"]: k for k in api.as_user("GET", f"{API}/knowledge-bases").json()["items"]}
    assert listed[kb["id"]] == got
    assert listed[other["id"]]["disk_bytes"] == listed[other["id"]]["memory_bytes"] == 0
