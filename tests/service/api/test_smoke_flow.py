"""One pass through the main flow on both backends (the detailed tests live beside it)."""

from typing import Any


def test_sequence_flow_with_fake_worker(api: Any, fake_worker: Any, ip_task: dict) -> None:
    worker = fake_worker
    worker.probe(ip_task["probe_job_id"])
    task = api.as_user("GET", f"/api/v1/tasks/{ip_task['id']}").json()
    assert task["status"] == "ready" and task["kind"] == "continuous"

    created = api.as_user(
        "POST",
        "/api/v1/sequences",
        json={"name": "s", "tasks": [ip_task["id"], ip_task["id"]], "budget": "smoke"},
    )
    assert created.status_code == 202, created.text
    sequence = created.json()
    assert created.headers["location"] == f"/api/v1/sequences/{sequence['id']}"
    job = worker.start(sequence["job_id"])["job"]
    assert job["spec"]["tasks"][0]["env_id"] == "InvertedPendulum-v5"
    entry = worker.entry(sequence["knowledge_base_id"], ip_task["id"], "seq-1-step-0").json()
    worker.step(sequence["id"], 0, status="succeeded", entry_id=entry["id"])
    worker.step(sequence["id"], 1, status="running", similarity={str(entry["id"]): 0.5})
    worker.step(sequence["id"], 1, status="succeeded", source_entry_id=entry["id"])
    assert worker.succeed(sequence["job_id"], {"steps": 2}).status_code == 200

    body = api.as_user("GET", f"/api/v1/sequences/{sequence['id']}").json()
    assert body["status"] == "succeeded"
    assert [s["status"] for s in body["steps"]] == ["succeeded", "succeeded"]
    assert body["steps"][1]["similarity"] == {str(entry["id"]): 0.5}
    matrix = api.as_user("GET", f"/api/v1/similarity-matrices/{body['similarity_matrix_id']}")
    assert matrix.json()["values"] == [[None], [0.5]]
