"""Results workers post: runs (natural key), metric batches, knowledge-base entries, steps."""

from __future__ import annotations

from typing import Any

RUNS = "/api/v1/worker/runs"


# ---- helpers --------------------------------------------------------------------------------


def _metrics(api: Any, run_id: int, key: str = "episode_return") -> Any:
    return api.as_user("GET", f"/api/v1/runs/{run_id}/metrics", params={"key": key})


def _entries(api: Any, kb_id: int) -> list[dict[str, Any]]:
    response = api.as_user("GET", f"/api/v1/knowledge-bases/{kb_id}/entries")
    assert response.status_code == 200, response.text
    items: list[dict[str, Any]] = response.json()["items"]
    return items


def _post_entry(api: Any, kb_id: int, body: dict[str, Any], key: str | None) -> Any:
    headers = {"Idempotency-Key": key} if key else {}
    return api.as_worker(
        "POST", f"/api/v1/worker/knowledge-bases/{kb_id}/entries", json=body, headers=headers
    )


# ---- runs -----------------------------------------------------------------------------------


def test_a_run_is_created_once_per_job_name_and_seed(api: Any, running_job: int) -> None:
    body = {"job_id": running_job, "name": "transfer", "seed": 0, "config": {"lr": 0.0003}}
    first = api.as_worker("POST", RUNS, json=body)
    assert first.status_code == 201, first.text
    run = first.json()
    assert first.headers["location"] == f"/api/v1/runs/{run['id']}"
    assert (run["job_id"], run["name"], run["seed"]) == (running_job, "transfer", 0)
    assert run["config"] == {"lr": 0.0003}

    second = api.as_worker("POST", RUNS, json=body)
    assert second.status_code == 200, second.text
    assert second.json()["id"] == run["id"]

    other_seed = api.as_worker("POST", RUNS, json={**body, "seed": 1})
    other_name = api.as_worker("POST", RUNS, json={**body, "name": "baseline"})
    assert (other_seed.status_code, other_name.status_code) == (201, 201)
    ids = {run["id"], other_seed.json()["id"], other_name.json()["id"]}
    assert len(ids) == 3
    listed = api.as_user("GET", "/api/v1/runs", params={"job_id": running_job}).json()
    assert sorted(r["id"] for r in listed["items"]) == sorted(ids)


def test_a_run_needs_a_running_job(
    api: Any, fake_worker: Any, ip_task: dict[str, Any], problem: Any
) -> None:
    queued = ip_task["probe_job_id"]
    problem(api.as_worker("POST", RUNS, json={"job_id": queued, "name": "t", "seed": 0}), 409)
    fake_worker.probe(queued)  # now succeeded
    problem(api.as_worker("POST", RUNS, json={"job_id": queued, "name": "t", "seed": 0}), 409)
    problem(
        api.as_worker("POST", RUNS, json={"job_id": 987654, "name": "t", "seed": 0}),
        422,
        "job_id",
    )
    assert api.as_user("GET", "/api/v1/runs").json()["items"] == []


def test_a_run_with_a_negative_seed_is_rejected(api: Any, running_job: int, problem: Any) -> None:
    response = api.as_worker("POST", RUNS, json={"job_id": running_job, "name": "t", "seed": -1})
    problem(response, 422, "seed")


# ---- metric batches -------------------------------------------------------------------------


def test_a_batch_of_thousands_of_points_is_accepted(
    api: Any, fake_worker: Any, run_id: int
) -> None:
    steps = list(range(0, 50_000, 10))
    values = [float(i % 97) - 40.5 for i in range(len(steps))]
    response = fake_worker.metrics(run_id, "episode_return", steps, values)
    assert response.status_code == 200, response.text
    assert response.json() == {"run_id": run_id, "points": 5000}
    series = _metrics(api, run_id).json()
    assert series["total_points"] == 5000
    assert [p["step"] for p in series["points"]] == steps
    assert [p["value"] for p in series["points"]] == values


def test_one_batch_can_carry_several_keys(api: Any, run_id: int) -> None:
    batch = {
        "series": [
            {"key": "episode_return", "steps": [0, 1], "values": [1.0, 2.0]},
            {"key": "critic_loss", "steps": [0, 1, 2], "values": [0.5, 0.25, 0.125]},
        ]
    }
    response = api.as_worker("POST", f"{RUNS}/{run_id}/metrics", json=batch)
    assert response.status_code == 200, response.text
    assert response.json()["points"] == 5
    assert api.as_user("GET", f"/api/v1/runs/{run_id}").json()["metric_keys"] == [
        "critic_loss",
        "episode_return",
    ]
    assert _metrics(api, run_id, "critic_loss").json()["total_points"] == 3


def test_nan_and_infinities_are_rejected(api: Any, run_id: int, problem: Any) -> None:
    for bad in ("NaN", "Infinity", "-Infinity"):
        raw = f'{{"series": [{{"key": "loss", "steps": [0, 1], "values": [1.0, {bad}]}}]}}'
        response = api.as_worker(
            "POST",
            f"{RUNS}/{run_id}/metrics",
            content=raw,
            headers={"Content-Type": "application/json"},
        )
        problem(response, 422, "series[0].values[1]")
    problem(_metrics(api, run_id, "loss"), 404)


def test_steps_and_values_of_different_lengths_are_rejected(
    api: Any, fake_worker: Any, run_id: int, problem: Any
) -> None:
    problem(fake_worker.metrics(run_id, "episode_return", [0, 1, 2], [1.0, 2.0]), 422)
    problem(fake_worker.metrics(run_id, "episode_return", [0, 0], [1.0, 2.0]), 422)
    problem(_metrics(api, run_id), 404)


def test_a_batch_over_max_metric_points_is_413(api: Any, run_id: int, problem: Any) -> None:
    limit = api.settings.max_metric_points
    half = limit // 2
    batch = {
        "series": [
            {"key": "a", "steps": list(range(half)), "values": [0.0] * half},
            {
                "key": "b",
                "steps": list(range(limit - half + 1)),
                "values": [0.0] * (limit - half + 1),
            },
        ]
    }
    problem(api.as_worker("POST", f"{RUNS}/{run_id}/metrics", json=batch), 413)
    assert api.as_user("GET", f"/api/v1/runs/{run_id}").json()["metric_keys"] == []
    assert api.app.state.stores.runs.count_points(run_id) == 0


def test_metrics_of_a_finished_job_are_refused(
    api: Any, fake_worker: Any, running_job: int, run_id: int, problem: Any
) -> None:
    assert fake_worker.metrics(run_id, "episode_return", [0], [1.0]).status_code == 200
    assert fake_worker.succeed(running_job, {"final_return": 1.0}).status_code == 200
    problem(fake_worker.metrics(run_id, "episode_return", [1], [2.0]), 409)
    assert _metrics(api, run_id).json()["total_points"] == 1


def test_metrics_of_a_cancelled_job_are_refused(
    api: Any, fake_worker: Any, running_job: int, run_id: int, problem: Any
) -> None:
    assert api.as_user("POST", f"/api/v1/jobs/{running_job}/cancel").status_code == 202
    problem(fake_worker.metrics(run_id, "episode_return", [0], [1.0]), 409)


def test_metrics_of_an_unknown_run_are_404(fake_worker: Any, problem: Any) -> None:
    problem(fake_worker.metrics(987654, "episode_return", [0], [1.0]), 404)


def test_users_cannot_post_metrics(api: Any, run_id: int, problem: Any) -> None:
    batch = {"series": [{"key": "episode_return", "steps": [0], "values": [1.0]}]}
    problem(api.as_user("POST", f"{RUNS}/{run_id}/metrics", json=batch), 403)
    problem(_metrics(api, run_id), 404)


# ---- knowledge-base entries -----------------------------------------------------------------


def test_an_entry_needs_an_idempotency_key(
    api: Any, kb: int, ip_task: dict[str, Any], problem: Any
) -> None:
    body = {"task_id": ip_task["id"], "n_transitions": 1000}
    problem(_post_entry(api, kb, body, None), 422, "Idempotency-Key")
    assert _entries(api, kb) == []


def test_an_entry_replayed_with_its_key_is_stored_once(
    api: Any, fake_worker: Any, kb: int, ip_task: dict[str, Any]
) -> None:
    first = fake_worker.entry(kb, ip_task["id"], "kb-entry-1", final_return=812.5)
    assert first.status_code == 201, first.text
    entry = first.json()
    assert first.headers["location"] == f"/api/v1/knowledge-bases/{kb}/entries/{entry['id']}"
    assert "idempotent-replayed" not in first.headers
    again = fake_worker.entry(kb, ip_task["id"], "kb-entry-1", final_return=812.5)
    assert again.json()["id"] == entry["id"]
    assert again.headers.get("idempotent-replayed") == "true"

    entries = _entries(api, kb)
    assert [e["id"] for e in entries] == [entry["id"]]
    stored = entries[0]
    assert stored["task_id"] == ip_task["id"]
    assert stored["n_transitions"] == 1000
    assert stored["final_return"] == 812.5
    assert stored["created_at"]


def test_all_worker_tokens_share_one_idempotency_scope(
    api: Any, fake_worker: Any, kb: int, ip_task: dict[str, Any]
) -> None:
    first = fake_worker.entry(kb, ip_task["id"], "shared-key")
    assert first.status_code == 201, first.text
    secret = api.app.state.stores.tokens.create("second worker", "worker")
    body = {"task_id": ip_task["id"], "n_transitions": 1000, "final_return": 1.0}
    again = api.client.post(
        f"/api/v1/worker/knowledge-bases/{kb}/entries",
        json=body,
        headers={"Authorization": f"Bearer {secret}", "Idempotency-Key": "shared-key"},
    )
    assert again.json()["id"] == first.json()["id"], again.text
    assert again.headers.get("idempotent-replayed") == "true"
    assert len(_entries(api, kb)) == 1


def test_a_key_reused_for_another_entry_is_rejected(
    api: Any, fake_worker: Any, kb: int, ip_task: dict[str, Any], problem: Any
) -> None:
    assert fake_worker.entry(kb, ip_task["id"], "k").status_code == 201
    problem(fake_worker.entry(kb, ip_task["id"], "k", n_transitions=5), 422, "Idempotency-Key")
    assert len(_entries(api, kb)) == 1


def test_an_entry_naming_unknown_ids_is_rejected(
    api: Any, kb: int, ip_task: dict[str, Any], problem: Any
) -> None:
    for field in ("task_id", "policy_artifact_id", "dataset_artifact_id"):
        body = {"task_id": ip_task["id"], "n_transitions": 10, field: 987654}
        problem(_post_entry(api, kb, body, f"bad-{field}"), 422, field)
    assert _entries(api, kb) == []


def test_an_entry_for_a_job_that_is_not_running_conflicts(
    api: Any, fake_worker: Any, kb: int, ip_task: dict[str, Any], running_job: int, problem: Any
) -> None:
    probe_job = ip_task["probe_job_id"]  # still queued
    problem(fake_worker.entry(kb, ip_task["id"], "e-queued", job_id=probe_job), 409)
    assert fake_worker.succeed(running_job, {}).status_code == 200
    problem(fake_worker.entry(kb, ip_task["id"], "e-done", job_id=running_job), 409)
    problem(fake_worker.entry(kb, ip_task["id"], "e-gone", job_id=987654), 422, "job_id")
    assert _entries(api, kb) == []


def test_an_entry_of_a_running_job_records_the_job(
    api: Any, fake_worker: Any, kb: int, ip_task: dict[str, Any], running_job: int
) -> None:
    response = fake_worker.entry(kb, ip_task["id"], "e-running", job_id=running_job)
    assert response.status_code == 201, response.text
    assert response.json()["job_id"] == running_job
    assert [e["job_id"] for e in _entries(api, kb)] == [running_job]


def test_an_entry_for_an_unknown_knowledge_base_is_404(
    fake_worker: Any, ip_task: dict[str, Any], problem: Any
) -> None:
    problem(fake_worker.entry(987654, ip_task["id"], "nowhere"), 404)


# ---- sequence steps -------------------------------------------------------------------------


def test_a_step_update_needs_a_running_sequence(
    api: Any, fake_worker: Any, sequence: dict[str, Any], problem: Any
) -> None:
    problem(fake_worker.step(sequence["id"], 0, status="running"), 409)
    fake_worker.start(sequence["job_id"])
    response = fake_worker.step(sequence["id"], 0, status="running", phase="training")
    assert response.status_code == 200, response.text
    step = response.json()
    assert (step["status"], step["phase"]) == ("running", "training")
    assert step["started_at"] is not None
    problem(fake_worker.step(sequence["id"], 5, status="running"), 404)


def test_a_step_update_keeps_what_it_leaves_out(
    api: Any, fake_worker: Any, sequence: dict[str, Any], ip_task: dict[str, Any]
) -> None:
    fake_worker.start(sequence["job_id"])
    entry = fake_worker.entry(sequence["knowledge_base_id"], ip_task["id"], "s0").json()
    fake_worker.step(sequence["id"], 0, status="running", job_id=sequence["job_id"])
    done = fake_worker.step(
        sequence["id"], 0, status="succeeded", entry_id=entry["id"], total_reward_ratio=1.25
    )
    assert done.status_code == 200, done.text
    step = api.as_user("GET", f"/api/v1/sequences/{sequence['id']}").json()["steps"][0]
    assert step["status"] == "succeeded"
    assert step["job_id"] == sequence["job_id"]
    assert step["entry_id"] == entry["id"]
    assert step["total_reward_ratio"] == 1.25
    assert step["finished_at"] is not None


def test_a_step_cannot_name_an_entry_of_another_knowledge_base(
    api: Any,
    fake_worker: Any,
    sequence: dict[str, Any],
    kb: int,
    ip_task: dict[str, Any],
    problem: Any,
) -> None:
    fake_worker.start(sequence["job_id"])
    foreign = fake_worker.entry(kb, ip_task["id"], "foreign").json()
    problem(fake_worker.step(sequence["id"], 1, source_entry_id=foreign["id"]), 422)
    step = api.as_user("GET", f"/api/v1/sequences/{sequence['id']}").json()["steps"][1]
    assert step["source_entry_id"] is None
