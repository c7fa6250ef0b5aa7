"""Knowledge-base entries with their task, maker, transfers and forgetting, and the lineage.

One knowledge base is shared by two sequences, driven through the worker endpoints the way a
worker drives them (entries posted, steps ``PATCH``ed with their source, entry and forgetting
records); a third sequence on another knowledge base must not leak into it.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import event

API = "/api/v1"


def new_task(api: Any, name: str, env_id: str = "CartPole-v1") -> dict[str, Any]:
    response = api.as_user("POST", f"{API}/tasks", json={"name": name, "env_id": env_id})
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


def new_kb(api: Any, name: str) -> int:
    response = api.as_user("POST", f"{API}/knowledge-bases", json={"name": name})
    assert response.status_code == 201, response.text
    kb_id: int = response.json()["id"]
    return kb_id


def submit(api: Any, fake_worker: Any, name: str, kb_id: int, tasks: list[int]) -> int:
    """A running sequence on ``kb_id``; its id."""
    body = {"name": name, "knowledge_base_id": kb_id, "tasks": tasks}
    response = api.as_user("POST", f"{API}/sequences", json=body)
    assert response.status_code == 202, response.text
    fake_worker.start(response.json()["job_id"])
    sequence_id: int = response.json()["id"]
    return sequence_id


def add_entry(fake_worker: Any, kb_id: int, task_id: int, key: str, **fields: Any) -> int:
    response = fake_worker.entry(kb_id, task_id, key, **fields)
    assert response.status_code == 201, response.text
    entry_id: int = response.json()["id"]
    return entry_id


def patch(fake_worker: Any, sequence_id: int, position: int, **fields: Any) -> None:
    response = fake_worker.step(sequence_id, position, **fields)
    assert response.status_code == 200, response.text


def forgot(entry_id: int, stored: float | None, current: float) -> dict[str, Any]:
    change = None if stored is None else current - stored
    return {
        "entry_id": entry_id,
        "stored_return": stored,
        "current_return": current,
        "change": change,
    }


def entries(api: Any, kb_id: int, **params: Any) -> list[dict[str, Any]]:
    response = api.as_user("GET", f"{API}/knowledge-bases/{kb_id}/entries", params=params)
    assert response.status_code == 200, response.text
    items: list[dict[str, Any]] = response.json()["items"]
    return items


def by_id(api: Any, kb_id: int) -> dict[int, dict[str, Any]]:
    return {entry["id"]: entry for entry in entries(api, kb_id, limit=500)}


def build(api: Any, fake_worker: Any, ip_task: dict[str, Any]) -> dict[str, int]:
    """Sequences A (ip, cart) and B (cart, ip) on one base, interleaved, and a stray C.

    A0 makes e1; B0 transfers from e1 and makes e2 (forgetting: e1); A1 transfers from e1 and
    makes e3 (forgetting: e1, e2, and junk); B1 transfers from e3 and is still running (its
    forgetting record does not count yet). ``loose`` is an entry no sequence made.
    """
    ip, cart = ip_task["id"], new_task(api, "cart")["id"]
    kb, other_kb = new_kb(api, "shared"), new_kb(api, "elsewhere")
    a = submit(api, fake_worker, "A", kb, [ip, cart])
    b = submit(api, fake_worker, "B", kb, [cart, ip])
    c = submit(api, fake_worker, "C", other_kb, [ip])

    e1 = add_entry(fake_worker, kb, ip, "a0", final_return=859.9, metadata={"name": "ip"})
    patch(fake_worker, a, 0, status="succeeded", entry_id=e1, metrics={"forgetting": []})
    patch(fake_worker, b, 0, status="running", source_entry_id=e1)
    e2 = add_entry(fake_worker, kb, cart, "b0", final_return=500.0, n_transitions=4000)
    b0 = [forgot(e1, 859.9, 1309.9)]
    patch(fake_worker, b, 0, status="succeeded", entry_id=e2, metrics={"forgetting": b0})
    patch(fake_worker, a, 1, status="running", source_entry_id=e1)
    e3 = add_entry(fake_worker, kb, cart, "a1", final_return=None)
    junk: list[Any] = ["not a record", {"entry_id": "x"}, {"entry_id": True}, 7, None]
    a1 = [forgot(e1, 859.9, 800.0), *junk, forgot(e2, 500.0, 450.0)]
    patch(fake_worker, a, 1, status="succeeded", entry_id=e3, metrics={"forgetting": a1})
    patch(fake_worker, b, 1, status="running", source_entry_id=e3)
    patch(fake_worker, b, 1, metrics={"forgetting": [forgot(e1, 859.9, 1.0)]})
    loose = add_entry(fake_worker, kb, ip, "loose")

    other = add_entry(fake_worker, other_kb, ip, "c0")
    odd = {"entry_id": str(other), "stored_return": 10**400, "current_return": "high"}
    stray = [forgot(e1, 1.0, 2.0), forgot(other, None, 3.0), odd]
    patch(fake_worker, c, 0, status="succeeded", entry_id=other, metrics={"forgetting": stray})
    names = {"a": a, "b": b, "c": c, "kb": kb, "other_kb": other_kb, "ip": ip, "cart": cart}
    return {**names, "e1": e1, "e2": e2, "e3": e3, "loose": loose, "other": other}


def test_entries_carry_task_maker_transfers_and_forgetting(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    ids = build(api, fake_worker, ip_task)
    a, b = ids["a"], ids["b"]
    got = by_id(api, ids["kb"])
    assert list(got) == [ids["e1"], ids["e2"], ids["e3"], ids["loose"]]

    e1 = got[ids["e1"]]
    assert e1["task_name"] == "ip-dense" and e1["metadata"] == {"name": "ip"}
    assert e1["made_by"] == {"sequence_id": a, "position": 0}
    assert e1["transferred_into"] == [
        {"sequence_id": a, "position": 1, "task_id": ids["cart"], "task_name": "cart",
         "entry_id": ids["e3"]},
        {"sequence_id": b, "position": 0, "task_id": ids["cart"], "task_name": "cart",
         "entry_id": ids["e2"]},
    ]  # fmt: skip
    # time order: B0 finished before A1 (not (sequence, position) order); B1 is unfinished
    assert e1["forgetting"] == [
        {"sequence_id": b, "position": 0, "stored_return": 859.9, "current_return": 1309.9,
         "change": 1309.9 - 859.9},
        {"sequence_id": a, "position": 1, "stored_return": 859.9, "current_return": 800.0,
         "change": 800.0 - 859.9},
    ]  # fmt: skip

    e2 = got[ids["e2"]]
    assert (e2["task_name"], e2["made_by"]) == ("cart", {"sequence_id": b, "position": 0})
    assert e2["transferred_into"] == []
    assert e2["forgetting"] == [
        {"sequence_id": a, "position": 1, "stored_return": 500.0, "current_return": 450.0,
         "change": -50.0},
    ]  # fmt: skip

    e3 = got[ids["e3"]]
    assert e3["made_by"] == {"sequence_id": a, "position": 1}
    assert e3["transferred_into"] == [
        {"sequence_id": b, "position": 1, "task_id": ids["ip"], "task_name": "ip-dense",
         "entry_id": None},
    ]  # fmt: skip
    assert e3["forgetting"] == []

    loose = got[ids["loose"]]
    assert loose["task_name"] == "ip-dense"
    assert (loose["made_by"], loose["transferred_into"], loose["forgetting"]) == (None, [], [])

    other = by_id(api, ids["other_kb"])[ids["other"]]
    assert other["made_by"] == {"sequence_id": ids["c"], "position": 0}
    assert other["forgetting"] == [
        {"sequence_id": ids["c"], "position": 0, "stored_return": None, "current_return": 3.0,
         "change": None},
        {"sequence_id": ids["c"], "position": 0, "stored_return": None, "current_return": None,
         "change": None},  # a string id, an integer beyond any float, a word: kept, as nulls
    ]  # fmt: skip


def test_one_entry_and_every_page_read_the_same(
    api: Any, fake_worker: Any, ip_task: dict[str, Any], problem: Any
) -> None:
    ids = build(api, fake_worker, ip_task)
    kb = ids["kb"]
    everything = entries(api, kb, limit=500)
    for entry in everything:
        one = api.as_user("GET", f"{API}/knowledge-bases/{kb}/entries/{entry['id']}")
        assert one.status_code == 200 and one.json() == entry
    paged: list[dict[str, Any]] = []
    cursor = None
    while True:
        params = {"limit": 1, **({"cursor": cursor} if cursor else {})}
        page = api.as_user("GET", f"{API}/knowledge-bases/{kb}/entries", params=params).json()
        paged.extend(page["items"])
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert paged == everything

    problem(api.as_user("GET", f"{API}/knowledge-bases/9999/entries"), 404)
    problem(api.as_user("GET", f"{API}/knowledge-bases/{kb}/entries/{ids['other']}"), 404)
    problem(api.as_user("GET", f"{API}/knowledge-bases/{kb}/entries/9999"), 404)


def test_a_posted_entry_answers_the_same_shape(
    api: Any, fake_worker: Any, kb: int, ip_task: dict[str, Any]
) -> None:
    response = fake_worker.entry(kb, ip_task["id"], "fresh")
    assert response.status_code == 201, response.text
    body = response.json()
    assert body["task_name"] == "ip-dense"
    assert (body["made_by"], body["transferred_into"], body["forgetting"]) == (None, [], [])
    replay = fake_worker.entry(kb, ip_task["id"], "fresh")
    assert replay.headers["idempotent-replayed"] == "true" and replay.json() == body
    assert entries(api, kb) == [body]


def test_lineage_is_the_transfer_graph_of_the_whole_base(
    api: Any, fake_worker: Any, ip_task: dict[str, Any], problem: Any
) -> None:
    ids = build(api, fake_worker, ip_task)
    a, b, e1, e2, e3 = ids["a"], ids["b"], ids["e1"], ids["e2"], ids["e3"]
    response = api.as_user("GET", f"{API}/knowledge-bases/{ids['kb']}/lineage")
    assert response.status_code == 200, response.text
    assert response.json() == {
        "knowledge_base_id": ids["kb"],
        "nodes": [
            {"entry_id": e1, "task_name": "ip-dense", "final_return": 859.9, "n_transitions": 1000},
            {"entry_id": e2, "task_name": "cart", "final_return": 500.0, "n_transitions": 4000},
            {"entry_id": e3, "task_name": "cart", "final_return": None, "n_transitions": 1000},
            {"entry_id": ids["loose"], "task_name": "ip-dense", "final_return": 1.0,
             "n_transitions": 1000},
        ],
        "edges": [
            {"source_entry_id": e1, "sequence_id": a, "position": 1, "entry_id": e3},
            {"source_entry_id": e1, "sequence_id": b, "position": 0, "entry_id": e2},
            {"source_entry_id": e3, "sequence_id": b, "position": 1, "entry_id": None},
        ],
    }  # fmt: skip
    other = api.as_user("GET", f"{API}/knowledge-bases/{ids['other_kb']}/lineage").json()
    assert [node["entry_id"] for node in other["nodes"]] == [ids["other"]]
    assert other["edges"] == []

    empty = new_kb(api, "empty")
    assert api.as_user("GET", f"{API}/knowledge-bases/{empty}/lineage").json() == {
        "knowledge_base_id": empty, "nodes": [], "edges": [],
    }  # fmt: skip
    problem(api.as_user("GET", f"{API}/knowledge-bases/9999/lineage"), 404)


def test_a_deleted_entry_leaves_the_graph_and_the_steps_that_named_it(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    ids = build(api, fake_worker, ip_task)
    kb, a, b, e1, e3 = ids["kb"], ids["a"], ids["b"], ids["e1"], ids["e3"]
    for sequence_id in (a, b):
        assert api.as_user("POST", f"{API}/sequences/{sequence_id}/cancel").status_code == 202
    assert api.as_user("DELETE", f"{API}/knowledge-bases/{kb}/entries/{e3}").status_code == 204

    lineage = api.as_user("GET", f"{API}/knowledge-bases/{kb}/lineage").json()
    assert e3 not in [node["entry_id"] for node in lineage["nodes"]]
    assert lineage["edges"] == [
        {"source_entry_id": e1, "sequence_id": a, "position": 1, "entry_id": None},
        {"source_entry_id": e1, "sequence_id": b, "position": 0, "entry_id": ids["e2"]},
    ]
    first = by_id(api, kb)[e1]
    assert [t["entry_id"] for t in first["transferred_into"]] == [None, ids["e2"]]
    # B1 was cancelled, so it is finished now: its forgetting record counts
    assert [(f["sequence_id"], f["position"]) for f in first["forgetting"]] == [
        (b, 0), (a, 1), (b, 1),
    ]  # fmt: skip


def test_a_page_of_entries_costs_a_fixed_number_of_statements(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    ids = build(api, fake_worker, ip_task)
    engine = api.app.state.stores.knowledge.ctx.sessions.engine
    url = f"{API}/knowledge-bases/{ids['kb']}/entries"

    def count(limit: int) -> int:
        statements: list[str] = []

        def record(_conn: Any, _cursor: Any, statement: str, *_args: Any) -> None:
            statements.append(statement)

        event.listen(engine, "before_cursor_execute", record)
        try:
            response = api.as_user("GET", url, params={"limit": limit})
        finally:
            event.remove(engine, "before_cursor_execute", record)
        assert response.status_code == 200 and len(response.json()["items"]) == limit
        return len([s for s in statements if "api_tokens" not in s])

    count(1)  # warm: the token is cached
    assert count(1) == count(4) <= 6
