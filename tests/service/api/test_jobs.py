"""``/api/v1/jobs`` over HTTP on both backends, plus the run and artifact lists jobs fill."""

from typing import Any

from tests.service.lists import ids, walk

API = "/api/v1"


def submit(api: Any, **body: Any) -> dict[str, Any]:
    response = api.as_user("POST", f"{API}/jobs", json=body)
    assert response.status_code == 202, response.text
    job: dict[str, Any] = response.json()
    assert response.headers["location"] == f"{API}/jobs/{job['id']}"
    return job


def get_job(api: Any, job_id: int) -> dict[str, Any]:
    response = api.as_user("GET", f"{API}/jobs/{job_id}")
    assert response.status_code == 200, response.text
    job: dict[str, Any] = response.json()
    return job


def child(api: Any, parent_id: int, key: str, kind: str = "align", **fields: Any) -> Any:
    """Fan out a child job through the worker endpoint (raw response)."""
    return api.as_worker(
        "POST",
        f"{API}/worker/jobs",
        json={"kind": kind, "parent_id": parent_id, **fields},
        headers={"Idempotency-Key": key},
    )


def kb_with_entry(api: Any, fake_worker: Any, task_id: int) -> tuple[dict, dict]:
    kb = api.as_user("POST", f"{API}/knowledge-bases", json={"name": "kb"}).json()
    entry = fake_worker.entry(kb["id"], task_id, f"entry-of-{kb['id']}").json()
    return kb, entry


def test_submit_every_kind(api: Any, fake_worker: Any, ip_task: dict) -> None:
    kb, entry = kb_with_entry(api, fake_worker, ip_task["id"])
    task_id = ip_task["id"]

    probe = submit(api, kind="probe", task_id=task_id)
    train = submit(
        api, kind="train", task_id=task_id, knowledge_base_id=kb["id"], steps=500, seeds=[0, 1]
    )
    align = submit(api, kind="align", task_id=task_id, entry_id=entry["id"], budget="smoke")
    transfer = submit(
        api, kind="transfer", task_id=task_id, knowledge_base_id=kb["id"], method="simknot-lss"
    )

    expected = {probe["id"]: "probe", train["id"]: "train", align["id"]: "align"}
    expected[transfer["id"]] = "transfer"
    queues = {"probe": "probe", "train": "train", "align": "align", "transfer": "train"}
    for job_id, kind in expected.items():
        job = get_job(api, job_id)
        assert job["kind"] == kind and job["queue"] == queues[kind]
        assert job["status"] == "queued" and job["progress"] == 0.0
        assert job["phase"] is None and job["error"] is None
        assert job["task_id"] == task_id and job["parent_id"] is None
        assert job["created_at"] and job["started_at"] is None and job["finished_at"] is None
        assert job["spec"]["task"]["env_id"] == "InvertedPendulum-v5"
        assert job["spec"]["kind"] == kind
    assert get_job(api, train["id"])["spec"]["knowledge_base_id"] == kb["id"]
    assert get_job(api, train["id"])["spec"]["seeds"] == [0, 1]
    assert get_job(api, train["id"])["spec"]["steps"] == 500
    assert get_job(api, train["id"])["spec"]["budget"] == "cpu"
    assert get_job(api, align["id"])["spec"]["knowledge_base_id"] == kb["id"]
    assert get_job(api, align["id"])["spec"]["entry_id"] == entry["id"]
    assert get_job(api, transfer["id"])["spec"]["method"] == "simknot-lss"
    assert ids(api, "/jobs")[-4:] == [probe["id"], train["id"], align["id"], transfer["id"]]


def test_bad_jobs_are_422_naming_the_field_and_change_nothing(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    kb, entry = kb_with_entry(api, fake_worker, ip_task["id"])
    task_id = ip_task["id"]
    before = ids(api, "/jobs")
    cases = [
        ({"kind": "probe", "task_id": 9999}, "task_id"),
        ({"kind": "probe"}, "task_id"),
        ({"kind": "probe", "task_id": "one"}, "task_id"),
        ({"kind": "train", "task_id": task_id, "knowledge_base_id": 9999}, "knowledge_base_id"),
        ({"kind": "train", "task_id": 9999, "knowledge_base_id": kb["id"]}, "task_id"),
        ({"kind": "train", "task_id": task_id, "steps": 0}, "steps"),
        ({"kind": "train", "task_id": task_id, "budget": "huge"}, "budget"),
        ({"kind": "train", "task_id": task_id, "seeds": []}, "seeds"),
        ({"kind": "align", "task_id": task_id, "entry_id": 9999}, "entry_id"),
        ({"kind": "align", "task_id": task_id}, "entry_id"),
        ({"kind": "align", "task_id": task_id, "knowledge_base_id": kb["id"]}, "entry_id"),
        ({"kind": "transfer", "task_id": task_id}, "knowledge_base_id"),
        ({"kind": "transfer", "task_id": task_id, "knowledge_base_id": 9999}, "knowledge_base_id"),
        (
            {"kind": "transfer", "task_id": task_id, "knowledge_base_id": kb["id"], "method": "x"},
            "method",
        ),
        ({"kind": "probe", "task_id": task_id, "entry_id": entry["id"]}, "entry_id"),
        ({"kind": "sequence", "task_id": task_id}, "kind"),
        ({"kind": "evaluate", "task_id": task_id}, "kind"),
        ({"task_id": task_id}, "kind"),
    ]
    for body, field in cases:
        problem(api.as_user("POST", f"{API}/jobs", json=body), 422, field)
        assert ids(api, "/jobs") == before, body


def test_job_lifecycle_is_visible(api: Any, fake_worker: Any, ip_task: dict) -> None:
    job = submit(api, kind="train", task_id=ip_task["id"])
    started = fake_worker.start(job["id"])
    assert started["attempt"] == 1
    assert started["job"]["spec"]["task"]["id"] == ip_task["id"]
    running = get_job(api, job["id"])
    assert running["status"] == "running" and running["started_at"] is not None
    assert running["worker"] == fake_worker.name

    ack = fake_worker.heartbeat(job["id"], progress=0.25, phase="training")
    assert ack.json() == {"status": "running", "cancel_requested": False}
    running = get_job(api, job["id"])
    assert (running["progress"], running["phase"]) == (0.25, "training")

    done = fake_worker.succeed(job["id"], {"final_return": 910.0})
    assert done.status_code == 200, done.text
    finished = get_job(api, job["id"])
    assert finished["status"] == "succeeded"
    assert finished["progress"] == 1.0
    assert finished["result"] == {"final_return": 910.0}
    assert finished["finished_at"] is not None and finished["error"] is None


def test_list_filters(api: Any, fake_worker: Any, ip_task: dict, problem: Any) -> None:
    probe_id = ip_task["probe_job_id"]
    sequence = api.as_user(
        "POST", f"{API}/sequences", json={"name": "s", "tasks": [ip_task["id"]]}
    ).json()
    other = api.as_user(
        "POST", f"{API}/sequences", json={"name": "o", "tasks": [ip_task["id"]]}
    ).json()
    train = submit(api, kind="train", task_id=ip_task["id"])
    sequence_job = sequence["job_id"]
    fake_worker.start(sequence_job)
    align_ids = [child(api, sequence_job, f"a-{i}").json()["id"] for i in range(2)]
    transfer_id = child(api, sequence_job, "t", kind="transfer").json()["id"]
    fake_worker.start(train["id"])
    fake_worker.succeed(train["id"], {})

    assert ids(api, "/jobs", sequence_id=sequence["id"]) == [sequence_job, *align_ids, transfer_id]
    assert ids(api, "/jobs", sequence_id=other["id"]) == [other["job_id"]]
    assert ids(api, "/jobs", sequence_id=9999) == []
    assert ids(api, "/jobs", parent_id=sequence_job) == [*align_ids, transfer_id]
    assert ids(api, "/jobs", parent_id=train["id"]) == []
    assert ids(api, "/jobs", kind="probe") == [probe_id]
    assert ids(api, "/jobs", kind="align") == align_ids
    assert ids(api, "/jobs", kind="train") == [train["id"]]
    assert ids(api, "/jobs", kind="transfer") == [transfer_id]
    assert ids(api, "/jobs", kind="sequence") == [sequence_job, other["job_id"]]
    assert ids(api, "/jobs", status="running") == [sequence_job]
    assert ids(api, "/jobs", status="succeeded") == [train["id"]]
    assert ids(api, "/jobs", status="queued") == [
        probe_id,
        other["job_id"],
        *align_ids,
        transfer_id,
    ]
    assert ids(api, "/jobs", status="failed") == []
    assert ids(api, "/jobs", kind="align", status="queued", parent_id=sequence_job) == align_ids
    assert ids(api, "/jobs", kind="sequence", sequence_id=other["id"]) == [other["job_id"]]

    problem(api.as_user("GET", f"{API}/jobs", params={"status": "done"}), 422, "status")
    problem(api.as_user("GET", f"{API}/jobs", params={"kind": "evaluate"}), 422, "kind")
    problem(api.as_user("GET", f"{API}/jobs", params={"sequence_id": "abc"}), 422, "sequence_id")


def test_cancel(api: Any, fake_worker: Any, ip_task: dict, problem: Any) -> None:
    queued = submit(api, kind="probe", task_id=ip_task["id"])
    response = api.as_user("POST", f"{API}/jobs/{queued['id']}/cancel")
    assert response.status_code == 202, response.text
    assert response.json()["status"] == "cancelled"
    job = get_job(api, queued["id"])
    assert job["status"] == "cancelled" and job["cancel_requested"] is True
    assert job["finished_at"] is not None
    again = api.as_user("POST", f"{API}/jobs/{queued['id']}/cancel")
    assert again.status_code == 202 and again.json()["status"] == "cancelled"
    problem(
        api.as_worker("POST", f"{API}/worker/jobs/{queued['id']}/start", json={"worker": "w"}), 409
    )

    running = submit(api, kind="train", task_id=ip_task["id"])
    fake_worker.start(running["id"])
    assert api.as_user("POST", f"{API}/jobs/{running['id']}/cancel").status_code == 202
    ack = fake_worker.heartbeat(running["id"], progress=0.5)
    assert ack.json() == {"status": "cancelled", "cancel_requested": True}
    problem(fake_worker.succeed(running["id"], {}), 409)
    assert get_job(api, running["id"])["status"] == "cancelled"

    succeeded = ip_task["probe_job_id"]
    fake_worker.probe(succeeded)
    problem(api.as_user("POST", f"{API}/jobs/{succeeded}/cancel"), 409)
    assert get_job(api, succeeded)["status"] == "succeeded"
    failed = submit(api, kind="train", task_id=ip_task["id"])
    fake_worker.start(failed["id"])
    fake_worker.fail(failed["id"], "diverged")
    problem(api.as_user("POST", f"{API}/jobs/{failed['id']}/cancel"), 409)
    assert get_job(api, failed["id"])["status"] == "failed"
    problem(api.as_user("POST", f"{API}/jobs/9999/cancel"), 404)


def test_cancelling_a_parent_cancels_its_children(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    kb, _ = kb_with_entry(api, fake_worker, ip_task["id"])
    parent = submit(api, kind="transfer", task_id=ip_task["id"], knowledge_base_id=kb["id"])
    problem(child(api, parent["id"], "too-early"), 409)  # the parent is not running yet
    fake_worker.start(parent["id"])

    first = child(api, parent["id"], "c-1", spec={"entry": 1}, task_id=ip_task["id"])
    assert first.status_code == 201, first.text
    assert first.headers["location"] == f"{API}/jobs/{first.json()['id']}"
    assert first.json()["parent_id"] == parent["id"]
    assert first.json()["queue"] == "align" and first.json()["status"] == "queued"
    replay = child(api, parent["id"], "c-1", spec={"entry": 1}, task_id=ip_task["id"])
    assert replay.status_code == 201
    assert replay.headers["idempotent-replayed"] == "true"
    assert replay.json()["id"] == first.json()["id"]
    problem(child(api, parent["id"], "c-1", spec={"entry": 2}), 422, "Idempotency-Key")
    no_key = api.as_worker(
        "POST", f"{API}/worker/jobs", json={"kind": "align", "parent_id": parent["id"]}
    )
    problem(no_key, 422, "Idempotency-Key")
    problem(child(api, 9999, "orphan"), 422, "parent_id")

    problem(child(api, parent["id"], "c-gpu", queue="gpu"), 422, "queue")  # nobody consumes it
    second = child(api, parent["id"], "c-2", queue="train").json()
    assert second["queue"] == "train"
    finished = child(api, parent["id"], "c-3").json()
    fake_worker.start(finished["id"])
    fake_worker.succeed(finished["id"], {"similarity": 0.4})
    fake_worker.start(second["id"])
    grandchild = child(api, second["id"], "g-1", kind="train").json()
    children = [first.json()["id"], second["id"], finished["id"]]
    assert ids(api, "/jobs", parent_id=parent["id"]) == children
    assert ids(api, "/jobs", parent_id=second["id"]) == [grandchild["id"]]

    response = api.as_user("POST", f"{API}/jobs/{parent['id']}/cancel")
    assert response.status_code == 202
    statuses = {job_id: get_job(api, job_id)["status"] for job_id in [*children, grandchild["id"]]}
    assert statuses == {
        first.json()["id"]: "cancelled",
        second["id"]: "cancelled",
        finished["id"]: "succeeded",
        grandchild["id"]: "cancelled",
    }
    assert get_job(api, parent["id"])["status"] == "cancelled"
    assert fake_worker.heartbeat(second["id"]).json()["cancel_requested"] is True
    assert ids(api, "/jobs", parent_id=parent["id"], status="cancelled") == children[:2]


def test_idempotency_key_on_job_submit(api: Any, ip_task: dict, problem: Any) -> None:
    body = {"kind": "train", "task_id": ip_task["id"], "seeds": [4]}
    headers = {"Idempotency-Key": "job-key"}
    first = api.as_user("POST", f"{API}/jobs", json=body, headers=headers)
    assert first.status_code == 202
    assert "idempotent-replayed" not in first.headers
    before = ids(api, "/jobs")
    again = api.as_user("POST", f"{API}/jobs", json=body, headers=headers)
    assert again.status_code == 202
    assert again.headers["idempotent-replayed"] == "true"
    assert again.json()["id"] == first.json()["id"]
    assert ids(api, "/jobs") == before
    changed = {**body, "seeds": [5]}
    problem(
        api.as_user("POST", f"{API}/jobs", json=changed, headers=headers), 422, "Idempotency-Key"
    )
    assert ids(api, "/jobs") == before


def test_get_unknown_job_is_404(api: Any, problem: Any) -> None:
    body = problem(api.as_user("GET", f"{API}/jobs/777"), 404)
    assert "777" in body["detail"]


def test_jobs_pagination(api: Any, ip_task: dict, problem: Any) -> None:
    created = [ip_task["probe_job_id"]]
    created += [submit(api, kind="train", task_id=ip_task["id"])["id"] for _ in range(5)]

    assert walk(api, "/jobs", limit=2) == (created, 3)
    assert walk(api, "/jobs", limit=3) == (created, 2)
    assert walk(api, "/jobs", limit=2, kind="train") == (created[1:], 3)
    default = api.as_user("GET", f"{API}/jobs").json()
    assert [j["id"] for j in default["items"]] == created and default["next_cursor"] is None

    problem(api.as_user("GET", f"{API}/jobs", params={"limit": 0}), 422, "limit")
    problem(api.as_user("GET", f"{API}/jobs", params={"limit": 501}), 422, "limit")
    problem(api.as_user("GET", f"{API}/jobs", params={"cursor": "abc"}), 422, "cursor")


def test_runs_list_get_and_pagination(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    job = submit(api, kind="train", task_id=ip_task["id"])
    other = submit(api, kind="train", task_id=ip_task["id"])
    fake_worker.start(job["id"])
    fake_worker.start(other["id"])
    runs = [fake_worker.run(job["id"], name="train", seed=seed) for seed in range(5)]
    other_run = fake_worker.run(other["id"], name="train", seed=0)
    assert fake_worker.run(job["id"], name="train", seed=2) == runs[2]  # get, not create
    posted = fake_worker.metrics(runs[0], "episode_return", [0, 10, 20], [1.0, 2.0, 3.5])
    assert posted.status_code == 200, posted.text

    assert walk(api, "/runs", limit=2) == ([*runs, other_run], 3)
    assert walk(api, "/runs", limit=2, job_id=job["id"]) == (runs, 3)
    assert ids(api, "/runs", job_id=other["id"]) == [other_run]
    run = api.as_user("GET", f"{API}/runs/{runs[0]}").json()
    assert (run["job_id"], run["name"], run["seed"]) == (job["id"], "train", 0)
    assert run["metric_keys"] == ["episode_return"]
    curve = api.as_user("GET", f"{API}/runs/{runs[0]}/metrics").json()
    assert curve["points"] == [
        {"step": 0, "value": 1.0},
        {"step": 10, "value": 2.0},
        {"step": 20, "value": 3.5},
    ]
    problem(api.as_user("GET", f"{API}/runs", params={"limit": 501}), 422, "limit")
    problem(api.as_user("GET", f"{API}/runs", params={"cursor": "zz"}), 422, "cursor")


def test_artifacts_list_and_pagination(api: Any, problem: Any) -> None:
    created = []
    for i in range(5):
        response = api.as_worker(
            "POST",
            f"{API}/worker/artifacts",
            json={"kind": "policy", "filename": f"policy-{i}.pt", "metadata": {"i": i}},
            headers={"Idempotency-Key": f"artifact-{i}"},
        )
        assert response.status_code == 201, response.text
        created.append(response.json()["id"])

    assert walk(api, "/artifacts", limit=2) == (created, 3)
    assert walk(api, "/artifacts", limit=5) == (created, 1)
    artifact = api.as_user("GET", f"{API}/artifacts/{created[1]}").json()
    assert artifact["filename"] == "policy-1.pt" and artifact["metadata"] == {"i": 1}
    assert artifact["stored"] is False
    problem(api.as_user("GET", f"{API}/artifacts/{created[1]}/content"), 409)
    problem(api.as_user("GET", f"{API}/artifacts", params={"limit": 0}), 422, "limit")
    problem(api.as_user("GET", f"{API}/artifacts", params={"cursor": "@@"}), 422, "cursor")


def test_transfer_matrix_and_forced_source_jobs(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    kb, entry = kb_with_entry(api, fake_worker, ip_task["id"])
    other_kb, other_entry = kb_with_entry(api, fake_worker, ip_task["id"])
    task_id = ip_task["id"]
    matrix = submit(
        api, kind="transfer-matrix", task_ids=[task_id], knowledge_base_id=kb["id"], seeds=[0, 1]
    )
    job = get_job(api, matrix["id"])
    assert job["kind"] == "transfer-matrix" and job["queue"] == "sequence"
    assert job["task_id"] is None
    assert [t["id"] for t in job["spec"]["targets"]] == [task_id]
    assert job["spec"]["targets"][0]["env_id"] == "InvertedPendulum-v5"
    forced = submit(
        api, kind="transfer", task_id=task_id, knowledge_base_id=kb["id"],
        source_entry_id=entry["id"],
    )  # fmt: skip
    assert get_job(api, forced["id"])["spec"]["source_entry_id"] == entry["id"]
    # A top-level transfer mode is folded into the stored spec's budget.
    seeded = submit(
        api, kind="transfer-matrix", task_ids=[task_id], knowledge_base_id=kb["id"],
        seeds=[0], transfer_mode="seed",
    )  # fmt: skip
    spec = get_job(api, seeded["id"])["spec"]
    assert spec["budget"] == {"profile": "cpu", "transfer_mode": "seed"}
    assert "transfer_mode" not in spec
    rolled = submit(
        api, kind="transfer", task_id=task_id, knowledge_base_id=kb["id"],
        budget={"profile": "smoke"}, transfer_mode="roll-in",
    )  # fmt: skip
    assert get_job(api, rolled["id"])["spec"]["budget"] == {
        "profile": "smoke", "transfer_mode": "roll-in"
    }  # fmt: skip

    before = ids(api, "/jobs")
    matrix_body = {"kind": "transfer-matrix", "knowledge_base_id": kb["id"]}
    forced_body = {"kind": "transfer", "task_id": task_id, "knowledge_base_id": kb["id"]}
    cases = [
        ({**matrix_body, "task_ids": []}, "task_ids"),
        ({**matrix_body, "task_ids": [task_id, task_id]}, "task_ids"),
        ({**matrix_body, "task_ids": [task_id, 9999]}, "task_ids.1"),
        ({**matrix_body, "task_ids": list(range(1, 14))}, "task_ids"),
        ({**matrix_body, "task_id": task_id}, "task_ids"),
        ({"kind": "transfer-matrix", "task_ids": [task_id]}, "knowledge_base_id"),
        ({**matrix_body, "task_ids": [task_id], "knowledge_base_id": 9999}, "knowledge_base_id"),
        ({**matrix_body, "task_ids": [task_id], "method": "sac"}, "method"),
        ({**forced_body, "source_entry_id": other_entry["id"]}, "source_entry_id"),
        ({**forced_body, "source_entry_id": 9999}, "source_entry_id"),
        ({**forced_body, "source_entry_id": entry["id"], "method": "sac"}, "source_entry_id"),
        ({**forced_body, "transfer_mode": "copy"}, "transfer_mode"),
        ({**forced_body, "budget": {"transfer_mode": "copy"}}, "budget"),
        ({**matrix_body, "task_ids": [task_id], "transfer_mode": 1}, "transfer_mode"),
        (
            {**forced_body, "transfer_mode": "seed", "budget": {"transfer_mode": "roll-in"}},
            "disagrees",
        ),
    ]
    for body, field in cases:
        problem(api.as_user("POST", f"{API}/jobs", json=body), 422, field)
        assert ids(api, "/jobs") == before, body
    assert other_kb["id"] != kb["id"]
