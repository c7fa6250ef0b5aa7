"""Similarity matrices: rows written through sequence steps, and JSON / CSV / PNG reads."""

from __future__ import annotations

import csv
import io
from typing import Any

import pytest

API = "/api/v1"
MATRICES = f"{API}/similarity-matrices"


# ---- helpers --------------------------------------------------------------------------------


def _entries(fake_worker: Any, kb: int, task_id: int, n: int) -> list[int]:
    ids = []
    for i in range(n):
        response = fake_worker.entry(kb, task_id, f"entry-{i}")
        assert response.status_code == 201, response.text
        ids.append(response.json()["id"])
    return ids


def _running_sequence(api: Any, fake_worker: Any, task_id: int, steps: int) -> dict[str, Any]:
    response = api.as_user(
        "POST", f"{API}/sequences", json={"name": "matrix", "tasks": [task_id] * steps}
    )
    assert response.status_code == 202, response.text
    created: dict[str, Any] = response.json()
    fake_worker.start(created["job_id"])
    return created


@pytest.fixture
def running(api: Any, fake_worker: Any, ip_task: dict[str, Any]) -> dict[str, Any]:
    """A running two-step sequence (its matrix has two rows and no cells yet)."""
    return _running_sequence(api, fake_worker, ip_task["id"], 2)


@pytest.fixture
def matrix_id(running: dict[str, Any]) -> int:
    """The running sequence's matrix."""
    mid: int = running["similarity_matrix_id"]
    return mid


@pytest.fixture
def entries(fake_worker: Any, running: dict[str, Any], ip_task: dict[str, Any]) -> list[int]:
    """Two entries of the running sequence's knowledge base."""
    return _entries(fake_worker, running["knowledge_base_id"], ip_task["id"], 2)


def _put(
    fake_worker: Any,
    sequence: dict[str, Any],
    index: int,
    values: dict[Any, float],
    details: dict[str, Any] | None = None,
) -> Any:
    """Write row ``index`` the only way there is: as the similarity of step ``index``."""
    fields: dict[str, Any] = {"similarity": {str(k): v for k, v in values.items()}}
    if details is not None:
        fields["similarity_details"] = details
    return fake_worker.step(sequence["id"], index, **fields)


def _get(api: Any, matrix_id: int, **kwargs: Any) -> Any:
    response = api.as_user("GET", f"{MATRICES}/{matrix_id}", **kwargs)
    assert response.status_code == 200, response.text
    return response


def _steps(api: Any, sequence_id: int) -> list[dict[str, Any]]:
    response = api.as_user("GET", f"{API}/sequences/{sequence_id}")
    assert response.status_code == 200, response.text
    steps: list[dict[str, Any]] = response.json()["steps"]
    return steps


@pytest.fixture
def filled(fake_worker: Any, running: dict[str, Any], entries: list[int]) -> int:
    """Row 0 compared with both entries, row 1 with the second only."""
    e1, e2 = entries
    assert _put(fake_worker, running, 0, {e1: 0.5, e2: 0.25}).status_code == 200
    assert _put(fake_worker, running, 1, {e2: 0.75}).status_code == 200
    mid: int = running["similarity_matrix_id"]
    return mid


# ---- the routes that wrote matrices directly are gone ----------------------------------------


def test_matrices_are_written_only_through_sequence_steps(
    api: Any, matrix_id: int, problem: Any
) -> None:
    problem(
        api.as_worker(
            "POST", f"{API}/worker/similarity-matrices", json={"name": "m"},
            headers={"Idempotency-Key": "m"},
        ),
        404,
    )  # fmt: skip
    body = {"label": "r", "values": {}}
    problem(
        api.as_worker("PUT", f"{API}/worker/similarity-matrices/{matrix_id}/rows/0", json=body),
        404,
    )
    paths = api.client.get("/openapi.json").json()["paths"]
    assert not [path for path in paths if path.startswith(f"{API}/worker/similarity-matrices")]


def test_an_unknown_matrix_is_404(api: Any, problem: Any) -> None:
    problem(api.as_user("GET", f"{MATRICES}/987654"), 404)


# ---- reads ----------------------------------------------------------------------------------


def test_json_has_rows_columns_and_values_with_none_where_not_compared(
    api: Any, filled: int, entries: list[int], ip_task: dict[str, Any]
) -> None:
    response = _get(api, filled)
    assert response.headers["content-type"].startswith("application/json")
    body = response.json()
    assert body["id"] == filled
    assert body["rows"] == [
        {"label": "0: ip-dense", "task_id": ip_task["id"]},
        {"label": "1: ip-dense", "task_id": ip_task["id"]},
    ]
    assert [c["entry_id"] for c in body["columns"]] == entries
    assert all(c["label"] for c in body["columns"])
    assert body["values"] == [[0.5, 0.25], [None, 0.75]]


def test_accept_text_csv_gives_a_csv(api: Any, filled: int) -> None:
    response = _get(api, filled, headers={"Accept": "text/csv"})
    assert response.headers["content-type"].startswith("text/csv")
    columns = _get(api, filled).json()["columns"]
    rows = list(csv.reader(io.StringIO(response.text)))
    assert rows[0] == ["target", *(c["label"] for c in columns)]
    assert rows[1][0] == "0: ip-dense"
    assert [float(v) for v in rows[1][1:]] == [0.5, 0.25]
    assert rows[2] == ["1: ip-dense", "", "0.75"]
    assert len(rows) == 3


def test_accept_image_png_gives_a_png(api: Any, filled: int) -> None:
    response = _get(api, filled, headers={"Accept": "image/png"})
    assert response.headers["content-type"] == "image/png"
    assert response.content.startswith(b"\x89PNG\r\n\x1a\n")
    assert len(response.content) > 1000


def test_a_matrix_without_scores_still_renders(api: Any, matrix_id: int) -> None:
    assert _get(api, matrix_id, params={"format": "png"}).content.startswith(b"\x89PNG")
    csv_lines = _get(api, matrix_id, params={"format": "csv"}).text.splitlines()
    assert csv_lines == ["target", "0: ip-dense", "1: ip-dense"]


def test_format_overrides_accept(api: Any, filled: int) -> None:
    as_csv = _get(api, filled, params={"format": "csv"}, headers={"Accept": "image/png"})
    assert as_csv.headers["content-type"].startswith("text/csv")
    assert as_csv.text.startswith("target,")
    as_json = _get(api, filled, params={"format": "json"}, headers={"Accept": "text/csv"})
    assert as_json.json()["values"] == [[0.5, 0.25], [None, 0.75]]
    as_png = _get(api, filled, params={"format": "png"}, headers={"Accept": "text/html"})
    assert as_png.content.startswith(b"\x89PNG")


def test_accept_quality_values_are_honoured(api: Any, filled: int) -> None:
    response = _get(api, filled, headers={"Accept": "text/html, image/png;q=0.4, text/csv;q=0.8"})
    assert response.headers["content-type"].startswith("text/csv")


def test_an_unacceptable_accept_is_406(api: Any, filled: int, problem: Any) -> None:
    response = api.as_user("GET", f"{MATRICES}/{filled}", headers={"Accept": "text/html"})
    problem(response, 406)


def test_an_unknown_format_is_rejected(api: Any, filled: int, problem: Any) -> None:
    response = api.as_user("GET", f"{MATRICES}/{filled}", params={"format": "xlsx"})
    problem(response, 422, "format")


# ---- rows -----------------------------------------------------------------------------------


def test_reputting_a_row_replaces_its_values(
    api: Any, fake_worker: Any, running: dict[str, Any], filled: int, entries: list[int]
) -> None:
    e1 = entries[0]
    response = _put(fake_worker, running, 0, {e1: 0.9})
    assert response.status_code == 200, response.text
    assert response.json()["similarity"] == {str(e1): 0.9}
    assert _get(api, filled).json()["values"] == [[0.9, None], [None, 0.75]]
    # a column nobody scores any more disappears
    _put(fake_worker, running, 1, {e1: 0.1})
    body = _get(api, filled).json()
    assert [c["entry_id"] for c in body["columns"]] == [e1]
    assert body["values"] == [[0.9], [0.1]]


def test_a_row_naming_a_non_entry_is_rejected(
    api: Any, fake_worker: Any, running: dict[str, Any], filled: int, entries: list[int],
    problem: Any,
) -> None:  # fmt: skip
    before = _get(api, filled).json()
    for key in ("987654", "abc", "-1"):
        response = _put(fake_worker, running, 0, {entries[0]: 0.1, key: 0.3})
        problem(response, 422, f"similarity.{key}")
    assert _get(api, filled).json() == before


def test_a_row_with_a_non_finite_score_is_rejected(
    api: Any, running: dict[str, Any], filled: int, entries: list[int], problem: Any
) -> None:
    raw = f'{{"similarity": {{"{entries[0]}": NaN}}}}'
    response = api.as_worker(
        "PATCH",
        f"{API}/worker/sequences/{running['id']}/steps/0",
        content=raw,
        headers={"Content-Type": "application/json"},
    )
    problem(response, 422)
    assert _get(api, filled).json()["values"][0] == [0.5, 0.25]


def test_a_six_by_six_matrix_assembles_correctly(
    api: Any, fake_worker: Any, ip_task: dict[str, Any]
) -> None:
    sequence = _running_sequence(api, fake_worker, ip_task["id"], 6)
    ids = _entries(fake_worker, sequence["knowledge_base_id"], ip_task["id"], 6)
    expected = [[round(0.1 * i + 0.01 * j, 4) for j in range(6)] for i in range(6)]
    for i in reversed(range(6)):  # the index, not the order of the writes, orders the rows
        row = {ids[j]: expected[i][j] for j in range(6)}
        assert _put(fake_worker, sequence, i, row).status_code == 200
    matrix_id = sequence["similarity_matrix_id"]
    body = _get(api, matrix_id).json()
    assert [r["label"] for r in body["rows"]] == [f"{i}: ip-dense" for i in range(6)]
    assert [c["entry_id"] for c in body["columns"]] == ids
    assert body["values"] == expected
    lines = list(csv.reader(io.StringIO(_get(api, matrix_id, params={"format": "csv"}).text)))
    assert len(lines) == 7
    assert [[float(v) for v in line[1:]] for line in lines[1:]] == expected
    steps = _steps(api, sequence["id"])
    assert [s["similarity"] for s in steps] == [
        {str(ids[j]): expected[i][j] for j in range(6)} for i in range(6)
    ]


# ---- sequence matrices ----------------------------------------------------------------------


def test_step_similarity_writes_the_sequence_matrix_row(
    api: Any, fake_worker: Any, sequence: dict[str, Any], ip_task: dict[str, Any], problem: Any
) -> None:
    fake_worker.start(sequence["job_id"])
    kb = sequence["knowledge_base_id"]
    e1 = fake_worker.entry(kb, ip_task["id"], "s-0").json()["id"]
    e2 = fake_worker.entry(kb, ip_task["id"], "s-1").json()["id"]
    response = fake_worker.step(sequence["id"], 1, similarity={str(e1): 0.42, str(e2): 0.07})
    assert response.status_code == 200, response.text
    assert response.json()["similarity"] == {str(e1): 0.42, str(e2): 0.07}

    matrix = _get(api, sequence["similarity_matrix_id"]).json()
    assert matrix["sequence_id"] == sequence["id"]
    assert [r["task_id"] for r in matrix["rows"]] == [ip_task["id"]] * 2
    assert [c["entry_id"] for c in matrix["columns"]] == [e1, e2]
    assert matrix["values"] == [[None, None], [0.42, 0.07]]

    fake_worker.step(sequence["id"], 1, similarity={str(e1): 0.5})
    assert _get(api, sequence["similarity_matrix_id"]).json()["values"] == [[None], [0.5]]
    problem(fake_worker.step(sequence["id"], 0, similarity={"987654": 0.5}), 422)
    assert _get(api, sequence["similarity_matrix_id"]).json()["values"] == [[None], [0.5]]
    # a PATCH without similarity answers the row as it is
    status = fake_worker.step(sequence["id"], 1, status="running")
    assert status.json()["similarity"] == {str(e1): 0.5}

    listed = api.as_user("GET", MATRICES, params={"sequence_id": sequence["id"]}).json()
    assert [m["id"] for m in listed["items"]] == [sequence["similarity_matrix_id"]]


def _finish(fake_worker: Any, sequence: dict[str, Any]) -> None:
    """End the sequence's job (entries can be deleted only while no sequence runs)."""
    assert fake_worker.succeed(sequence["job_id"], {}).status_code == 200


def test_a_cached_matrix_follows_deleted_entries(
    api: Any, fake_worker: Any, running: dict[str, Any], matrix_id: int, entries: list[int]
) -> None:
    assert _put(fake_worker, running, 0, {entries[0]: 0.25, entries[1]: 0.75}).status_code == 200
    _finish(fake_worker, running)
    before = _get(api, matrix_id).json()  # now cached in this process
    assert [c["entry_id"] for c in before["columns"]] == entries
    kb = running["knowledge_base_id"]
    deleted = api.as_user("DELETE", f"{API}/knowledge-bases/{kb}/entries/{entries[0]}")
    assert deleted.status_code == 204
    after = _get(api, matrix_id).json()
    assert [c["entry_id"] for c in after["columns"]] == [entries[1]]
    assert after["values"] == [[0.75], [None]]
    assert after["updated_at"] > before["updated_at"]


def test_after_deleting_an_entry_the_steps_and_the_matrix_agree(
    api: Any, fake_worker: Any, running: dict[str, Any], matrix_id: int, entries: list[int]
) -> None:
    """Issue 14: the step kept its own copy of the scores, which outlived the entry."""
    e1, e2 = entries
    details = {str(e1): _details(), str(e2): _details(margin=0.2)}
    assert _put(fake_worker, running, 0, {e1: 0.25, e2: 0.75}, details).status_code == 200
    assert _put(fake_worker, running, 1, {e1: 0.5}).status_code == 200
    _finish(fake_worker, running)
    kb = running["knowledge_base_id"]
    assert api.as_user("DELETE", f"{API}/knowledge-bases/{kb}/entries/{e1}").status_code == 204

    steps = _steps(api, running["id"])
    assert [s["similarity"] for s in steps] == [{str(e2): 0.75}, {}]
    assert [s["similarity_details"] for s in steps] == [{str(e2): details[str(e2)]}, {}]
    matrix = _get(api, matrix_id).json()
    assert [c["entry_id"] for c in matrix["columns"]] == [e2]
    columns = [str(c["entry_id"]) for c in matrix["columns"]]
    from_matrix = [
        {e: v for e, v in zip(columns, row, strict=True) if v is not None}
        for row in matrix["values"]
    ]
    assert from_matrix == [s["similarity"] for s in steps]


# ---- details beside the scores ----------------------------------------------------------------


def _details(
    collapsed: bool = False, margin: float | None = 0.08, identity_seeds: int = 0
) -> dict[str, Any]:
    space = {
        "reconstruction_ratio": 1.05 if collapsed else 0.17,
        "mapped_spread": 0.0 if collapsed else 1.2,
        "code_cosine": 1.0 if collapsed else 0.79,
        "collapsed": collapsed,
    }
    return {
        "seeds": 3,
        "score_std": 0.01,
        "reference_scores": {"collapse": 0.75, "uniform": 0.33, "identity": 0.87},
        "margin": margin,
        "diagnostics": {"states": space, "actions": {**space, "collapsed": False}},
        "collapsed": collapsed,
        "identity_seeds": identity_seeds,
        "dynamics_seeds": 0,
        "hand_written_seeds": 0,
    }


def test_details_stand_beside_their_scores(
    api: Any, fake_worker: Any, running: dict[str, Any], matrix_id: int, entries: list[int]
) -> None:
    e1, e2 = entries
    details = {
        str(e1): _details(identity_seeds=2),
        str(e2): _details(collapsed=True, margin=-0.001),
    }
    response = _put(fake_worker, running, 0, {e1: 0.83, e2: 0.749}, details)
    assert response.status_code == 200, response.text
    assert response.json()["similarity_details"] == details
    assert _put(fake_worker, running, 1, {e2: 0.5}).status_code == 200  # a row without details
    matrix = _get(api, matrix_id).json()
    assert matrix["details"] == [[details[str(e1)], details[str(e2)]], [None, None]]
    assert len(matrix["warnings"]) == 1
    warning = matrix["warnings"][0]
    assert warning.startswith(f"0: ip-dense × entry {e2}: the states alignment collapsed")
    assert "-0.001" in warning
    # Re-writing the row without details clears them (a row is replaced whole).
    assert _put(fake_worker, running, 0, {e1: 0.83}).status_code == 200
    again = _get(api, matrix_id).json()
    assert again["details"][0][0] is None and again["warnings"] == []
    assert _steps(api, running["id"])[0]["similarity_details"] == {}


@pytest.mark.parametrize(
    ("details", "where"),
    [
        ({"999": _details()}, "similarity_details.999"),  # no score for that key
        ({"{e1}": {**_details(), "seeds": 0}}, "seeds"),
        ({"{e1}": {**_details(), "margin": "big"}}, "margin"),
        ({"{e1}": {**_details(), "reference_scores": {"oracle": 1.0}}}, "reference_scores"),
        ({"{e1}": {**_details(), "extra": 1}}, "extra"),
        ({"{e1}": {**_details(), "identity_seeds": -1}}, "identity_seeds"),
        ({"{e1}": {**_details(), "identity_seeds": True}}, "identity_seeds"),
        ({"{e1}": {**_details(), "dynamics_seeds": -1}}, "dynamics_seeds"),
        ({"{e1}": {k: v for k, v in _details().items() if k != "collapsed"}}, "collapsed"),
    ],
)
def test_bad_details_are_refused_and_change_nothing(
    api: Any, fake_worker: Any, running: dict[str, Any], matrix_id: int, entries: list[int],
    problem: Any, details: dict, where: str,
) -> None:  # fmt: skip
    e1 = entries[0]
    body = {k.replace("{e1}", str(e1)): v for k, v in details.items()}
    problem(_put(fake_worker, running, 0, {e1: 0.5}, body), 422, where)
    assert _get(api, matrix_id).json()["values"] == [[], []]
