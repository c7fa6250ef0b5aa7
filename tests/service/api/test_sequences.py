"""``/api/v1/sequences`` over HTTP on both backends: submit, read, list, cancel, delete."""

from typing import Any

import pytest

from tests.service.lists import ids, snapshot, walk

API = "/api/v1"


def submit(api: Any, **body: Any) -> dict[str, Any]:
    response = api.as_user("POST", f"{API}/sequences", json={"name": "seq", **body})
    assert response.status_code == 202, response.text
    created: dict[str, Any] = response.json()
    assert response.headers["location"] == f"{API}/sequences/{created['id']}"
    return created


def get_sequence(api: Any, sequence_id: int) -> dict[str, Any]:
    response = api.as_user("GET", f"{API}/sequences/{sequence_id}")
    assert response.status_code == 200, response.text
    body: dict[str, Any] = response.json()
    return body


def new_task(api: Any, name: str = "cp", env_id: str = "CartPole-v1") -> dict[str, Any]:
    response = api.as_user("POST", f"{API}/tasks", json={"name": name, "env_id": env_id})
    assert response.status_code == 201, response.text
    body: dict[str, Any] = response.json()
    return body


def test_submit_with_task_ids_makes_a_knowledge_base(
    api: Any, fake_worker: Any, ip_task: dict
) -> None:
    fake_worker.probe(ip_task["probe_job_id"])
    cartpole = new_task(api)
    kbs_before = ids(api, "/knowledge-bases")

    created = submit(api, name="pendulums", tasks=[ip_task["id"], cartpole["id"]], budget="smoke")
    assert created["status"] == "queued"
    assert ids(api, "/knowledge-bases") == [*kbs_before, created["knowledge_base_id"]]
    kb = api.as_user("GET", f"{API}/knowledge-bases/{created['knowledge_base_id']}").json()
    assert kb["name"] == "pendulums" and kb["n_entries"] == 0

    sequence = get_sequence(api, created["id"])
    assert sequence["id"] == created["id"]
    assert sequence["name"] == "pendulums"
    assert sequence["status"] == "queued"
    assert sequence["method"] == "simknot"
    assert sequence["budget"] == "smoke"
    assert sequence["seeds"] == [0]
    assert sequence["options"] == {
        "baseline": True,
        "guard": False,
        "discrete_similarity": "state",
        "concurrent_baseline": None,
        "reuse_baselines": True,
    }
    assert sequence["job_id"] == created["job_id"]
    assert sequence["similarity_matrix_id"] == created["similarity_matrix_id"]
    assert sequence["knowledge_base_id"] == created["knowledge_base_id"]
    assert sequence["finished_at"] is None
    steps = sequence["steps"]
    assert [s["position"] for s in steps] == [0, 1]
    assert [s["task_id"] for s in steps] == [ip_task["id"], cartpole["id"]]
    for step in steps:
        assert step["status"] == "queued"
        assert step["job_id"] is None and step["source_entry_id"] is None
        assert step["similarity"] == {} and step["total_reward_ratio"] is None

    job = api.as_user("GET", f"{API}/jobs/{created['job_id']}").json()
    assert (job["kind"], job["status"], job["sequence_id"]) == ("sequence", "queued", created["id"])
    assert [t["env_id"] for t in job["spec"]["tasks"]] == ["InvertedPendulum-v5", "CartPole-v1"]
    assert job["spec"]["knowledge_base_id"] == created["knowledge_base_id"]
    matrix = api.as_user("GET", f"{API}/similarity-matrices/{created['similarity_matrix_id']}")
    assert [r["task_id"] for r in matrix.json()["rows"]] == [ip_task["id"], cartpole["id"]]
    assert matrix.json()["values"] == [[], []]


def test_submit_with_inline_tasks_into_an_existing_kb(api: Any, ip_task: dict) -> None:
    kb = api.as_user("POST", f"{API}/knowledge-bases", json={"name": "shared"}).json()
    tasks_before = ids(api, "/tasks")
    kbs_before = ids(api, "/knowledge-bases")

    created = submit(
        api,
        name="mixed",
        knowledge_base_id=kb["id"],
        tasks=[
            ip_task["id"],
            {"name": "idp", "env_id": "InvertedDoublePendulum-v5", "threshold": 9000},
            {"name": "lake", "env_id": "FrozenLake-v1", "env_kwargs": {"map_name": "8x8"}},
        ],
        method="sac-fbo",
        budget={"profile": "smoke", "total_steps": 300},
        seeds=[0, 1, 2],
        baseline=False,
        guard=True,
        concurrent_baseline=False,
        reuse_baselines=False,
    )
    assert created["knowledge_base_id"] == kb["id"]
    assert ids(api, "/knowledge-bases") == kbs_before

    tasks_after = ids(api, "/tasks")
    new_ids = tasks_after[len(tasks_before) :]
    assert tasks_after[: len(tasks_before)] == tasks_before and len(new_ids) == 2
    sequence = get_sequence(api, created["id"])
    assert [s["task_id"] for s in sequence["steps"]] == [ip_task["id"], *new_ids]
    assert sequence["method"] == "sac-fbo"
    assert sequence["budget"] == {"profile": "smoke", "total_steps": 300}
    assert sequence["seeds"] == [0, 1, 2]
    assert sequence["options"] == {
        "baseline": False,
        "guard": True,
        "discrete_similarity": "state",
        "concurrent_baseline": False,
        "reuse_baselines": False,
    }

    idp = api.as_user("GET", f"{API}/tasks/{new_ids[0]}").json()
    assert (idp["name"], idp["env_id"], idp["threshold"]) == (
        "idp",
        "InvertedDoublePendulum-v5",
        9000,
    )
    assert idp["status"] == "probing" and isinstance(idp["probe_job_id"], int)
    lake = api.as_user("GET", f"{API}/tasks/{new_ids[1]}").json()
    assert lake["env_kwargs"] == {"map_name": "8x8"}
    probes = ids(api, "/jobs", kind="probe")
    assert {idp["probe_job_id"], lake["probe_job_id"]} <= set(probes)
    job = api.as_user("GET", f"{API}/jobs/{created['job_id']}").json()
    assert [t["id"] for t in job["spec"]["tasks"]] == [ip_task["id"], *new_ids]
    assert job["spec"]["method"] == "sac-fbo" and job["spec"]["seeds"] == [0, 1, 2]


def test_one_bad_inline_task_creates_nothing(api: Any, ip_task: dict, problem: Any) -> None:
    good = {"name": "idp", "env_id": "InvertedDoublePendulum-v5"}
    before = snapshot(api)
    cases = [
        ([good, {"name": "bad", "env_id": "NoSuchEnv-v0"}, good], "tasks[1].env_id"),
        (
            [
                ip_task["id"],
                good,
                {"name": "l", "env_id": "FrozenLake-v1", "env_kwargs": {"map_name": 8}},
            ],
            "tasks[2].env_kwargs.map_name",
        ),
        ([good, {"name": "bad", "env_id": "CartPole-v1", "reward": "nope"}], "tasks[1]"),
        ([good, 9999], "tasks[1]"),
    ]
    for tasks, field in cases:
        response = api.as_user("POST", f"{API}/sequences", json={"name": "s", "tasks": tasks})
        problem(response, 422, field)
        assert snapshot(api) == before, field


def test_inline_tasks_with_discretize(api: Any, fake_worker: Any) -> None:
    grid = {"bins": [8, 8], "low": [-1.2, -0.07], "high": [0.6, 0.07], "actions": None}
    tasks_before = ids(api, "/tasks")
    created = submit(
        api,
        name="discrete",
        tasks=[
            {"name": "mc-seed", "env_id": "MountainCar-v0", "discretize": "seed"},
            {"name": "mc-grid", "env_id": "MountainCar-v0", "discretize": grid},
            {"name": "pend", "env_id": "Pendulum-v1", "discretize": {**grid, "actions": 9}},
            {"name": "lake", "env_id": "FrozenLake-v1"},
        ],
        budget="smoke",
    )
    new_ids = ids(api, "/tasks")[len(tasks_before) :]
    expected = ["seed", grid, {**grid, "actions": 9}, None]
    assert len(new_ids) == 4
    for task_id, discretize in zip(new_ids, expected, strict=True):
        task = api.as_user("GET", f"{API}/tasks/{task_id}").json()
        assert task["discretize"] == discretize
        probe = api.as_user("GET", f"{API}/jobs/{task['probe_job_id']}").json()
        assert probe["spec"]["task"]["discretize"] == discretize
    claimed = fake_worker.start(created["job_id"])["job"]
    assert [t["discretize"] for t in claimed["spec"]["tasks"]] == expected
    assert claimed["spec"]["discrete_similarity"] == "state"


def test_discrete_similarity_round_trips(api: Any, ip_task: dict) -> None:
    for value in ("state", "action"):
        created = submit(api, tasks=[ip_task["id"]], discrete_similarity=value)
        sequence = get_sequence(api, created["id"])
        assert sequence["options"]["discrete_similarity"] == value
        job = api.as_user("GET", f"{API}/jobs/{created['job_id']}").json()
        assert job["spec"]["discrete_similarity"] == value
        assert job["spec"]["guard"] is False and job["spec"]["baseline"] is True
    default = get_sequence(api, submit(api, tasks=[ip_task["id"]])["id"])
    assert default["options"]["discrete_similarity"] == "state"


def test_bad_inline_discretize_creates_nothing(api: Any, ip_task: dict, problem: Any) -> None:
    good = {"name": "mc", "env_id": "MountainCar-v0", "discretize": "seed"}
    before = snapshot(api)
    for discretize in ("grid", 3, {"bins": [2], "low": [1.0], "high": [0.0]}, {"bins": [0]}):
        bad = {"name": "bad", "env_id": "MountainCar-v0", "discretize": discretize}
        body = {"name": "s", "tasks": [ip_task["id"], good, bad]}
        response = problem(api.as_user("POST", f"{API}/sequences", json=body), 422, "discretize")
        assert any(
            e["field"].startswith("tasks[2]") and "discretize" in e["field"]
            for e in response["errors"]
        ), response
        assert snapshot(api) == before, discretize


def test_a_budget_carries_the_numbers_of_discrete_tasks(api: Any, ip_task: dict) -> None:
    budget = {
        "profile": "smoke",
        "total_steps": 300,
        "discrete": {"episodes": 500, "sampling_episodes": 50, "gamma": 0.9},
    }
    created = submit(api, name="mixed", tasks=[ip_task["id"]], budget=budget)
    assert get_sequence(api, created["id"])["budget"] == budget


def test_a_budget_carries_the_shortlist(api: Any, ip_task: dict) -> None:
    budget = {"profile": "cpu", "shortlist": 3}
    created = submit(api, name="screened", tasks=[ip_task["id"]], budget=budget)
    assert get_sequence(api, created["id"])["budget"] == budget


@pytest.mark.parametrize("device", ["cpu", "cuda", "cuda:1", "auto"])
def test_a_budget_carries_the_device(api: Any, ip_task: dict, device: str) -> None:
    # Whether a worker has the GPU is the worker's to say (it fails the job if not).
    budget = {"profile": "cpu", "device": device}
    created = submit(api, name="placed", tasks=[ip_task["id"]], budget=budget)
    assert get_sequence(api, created["id"])["budget"] == budget


@pytest.mark.parametrize("identity_candidate", [True, False])
def test_a_budget_says_whether_the_identity_competes(
    api: Any, ip_task: dict, identity_candidate: bool
) -> None:
    budget = {"profile": "cpu", "identity_candidate": identity_candidate}
    created = submit(api, name="maps", tasks=[ip_task["id"]], budget=budget)
    assert get_sequence(api, created["id"])["budget"] == budget


@pytest.mark.parametrize(
    ("fields", "stored"),
    [
        ({"budget": {"profile": "cpu", "transfer_mode": "seed"}},
         {"profile": "cpu", "transfer_mode": "seed"}),
        ({"budget": "smoke", "transfer_mode": "roll-in"},
         {"profile": "smoke", "transfer_mode": "roll-in"}),
        ({"budget": {"profile": "cpu", "transfer_mode": "warm-start"},
          "transfer_mode": "warm-start"}, {"profile": "cpu", "transfer_mode": "warm-start"}),
        ({"budget": {"profile": "cpu", "bc_weight": 0.5, "judge_candidates": 0}},
         {"profile": "cpu", "bc_weight": 0.5, "judge_candidates": 0}),
    ],
)  # fmt: skip
def test_a_sequence_names_its_transfer_mode_in_its_budget(
    api: Any, ip_task: dict, fields: dict[str, Any], stored: dict[str, Any]
) -> None:
    created = submit(api, name="modes", tasks=[ip_task["id"]], **fields)
    assert get_sequence(api, created["id"])["budget"] == stored


def test_bad_sequences_are_422_and_change_nothing(api: Any, ip_task: dict, problem: Any) -> None:
    task_id = ip_task["id"]
    before = snapshot(api)
    cases = [
        ({"tasks": []}, "tasks"),
        ({}, "tasks"),
        ({"tasks": [9999]}, "tasks[0]"),
        ({"tasks": [0]}, "tasks[0]"),
        ({"tasks": [task_id], "knowledge_base_id": 9999}, "knowledge_base_id"),
        ({"tasks": [task_id], "method": "ppo"}, "method"),
        ({"tasks": [task_id], "method": "apgt", "guard": True}, "guard"),
        ({"tasks": [task_id], "budget": "huge"}, "budget"),
        ({"tasks": [task_id], "budget": {"warp_factor": 9}}, "budget"),
        ({"tasks": [task_id], "budget": {"profile": "cpu", "total_steps": -1}}, "budget"),
        ({"tasks": [task_id], "budget": {"profile": "gpu"}}, "budget"),
        ({"tasks": [task_id], "budget": {"shortlist": -1}}, "budget"),
        ({"tasks": [task_id], "budget": {"shortlist": "all"}}, "budget"),
        ({"tasks": [task_id], "budget": {"device": "gpu"}}, "budget"),
        ({"tasks": [task_id], "budget": {"device": 0}}, "budget"),
        ({"tasks": [task_id], "budget": {"device": "cuda:999"}}, "budget"),
        ({"tasks": [task_id], "budget": {"identity_candidate": 1}}, "budget"),
        ({"tasks": [task_id], "budget": {"identity_candidate": "yes"}}, "budget"),
        ({"tasks": [task_id], "budget": {"transfer_mode": "copy"}}, "budget"),
        ({"tasks": [task_id], "budget": {"transfer_mode": None}}, "budget"),
        ({"tasks": [task_id], "budget": {"bc_weight": -1}}, "budget"),
        ({"tasks": [task_id], "budget": {"bc_weight": True}}, "budget"),
        ({"tasks": [task_id], "budget": {"judge_steps": 0}}, "budget"),
        ({"tasks": [task_id], "budget": {"judge_candidates": -1}}, "budget"),
        ({"tasks": [task_id], "transfer_mode": "magic"}, "transfer_mode"),
        (
            {
                "tasks": [task_id],
                "transfer_mode": "seed",
                "budget": {"profile": "cpu", "transfer_mode": "roll-in"},
            },
            "disagrees",
        ),
        ({"tasks": [task_id], "budget": {"discrete": {"episodes": 0}}}, "budget"),
        ({"tasks": [task_id], "budget": {"discrete": {"total_steps": 9}}}, "budget"),
        ({"tasks": [task_id], "budget": {"discrete": {"gamma": 1.5}}}, "budget"),
        ({"tasks": [task_id], "budget": {"discrete": {"gamma": True}}}, "budget"),
        ({"tasks": [task_id], "budget": {"discrete": []}}, "budget"),
        (
            {"tasks": [task_id], "budget": {"discrete": {"episodes": 10, "sampling_episodes": 10}}},
            "budget",
        ),
        ({"tasks": [task_id], "seeds": [1, 1]}, "seeds"),
        ({"tasks": [task_id], "seeds": []}, "seeds"),
        ({"tasks": [task_id], "seeds": [-1]}, "seeds[0]"),
        ({"tasks": [task_id], "priority": "high"}, "priority"),
        ({"tasks": [task_id], "discrete_similarity": "both"}, "discrete_similarity"),
        ({"tasks": [task_id], "discrete_similarity": "State"}, "discrete_similarity"),
        ({"tasks": [task_id], "discrete_similarity": None}, "discrete_similarity"),
        ({"tasks": [task_id], "discrete_similarity": True}, "discrete_similarity"),
        ({"tasks": [task_id], "discrete_similarity": ["state"]}, "discrete_similarity"),
    ]
    for body, field in cases:
        response = api.as_user("POST", f"{API}/sequences", json={"name": "s", **body})
        problem(response, 422, field)
        assert snapshot(api) == before, body
    no_name = api.as_user("POST", f"{API}/sequences", json={"tasks": [task_id]})
    problem(no_name, 422, "name")
    assert snapshot(api) == before


def test_list_with_status_filter(api: Any, fake_worker: Any, ip_task: dict, problem: Any) -> None:
    queued = submit(api, name="q", tasks=[ip_task["id"]])
    running = submit(api, name="r", tasks=[ip_task["id"]])
    cancelled = submit(api, name="c", tasks=[ip_task["id"]])
    fake_worker.start(running["job_id"])
    assert api.as_user("POST", f"{API}/sequences/{cancelled['id']}/cancel").status_code == 202

    everything = api.as_user("GET", f"{API}/sequences").json()
    assert [s["id"] for s in everything["items"]] == [queued["id"], running["id"], cancelled["id"]]
    assert [s["status"] for s in everything["items"]] == ["queued", "running", "cancelled"]
    assert [s["name"] for s in everything["items"]] == ["q", "r", "c"]
    assert ids(api, "/sequences", status="queued") == [queued["id"]]
    assert ids(api, "/sequences", status="running") == [running["id"]]
    assert ids(api, "/sequences", status="cancelled") == [cancelled["id"]]
    assert ids(api, "/sequences", status="succeeded") == []
    problem(api.as_user("GET", f"{API}/sequences", params={"status": "paused"}), 422, "status")


def test_cancel_keeps_finished_steps_and_their_entries(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    created = submit(api, tasks=[ip_task["id"], ip_task["id"], ip_task["id"]])
    sequence_id, job_id = created["id"], created["job_id"]
    fake_worker.start(job_id)
    entry = fake_worker.entry(created["knowledge_base_id"], ip_task["id"], "s-0").json()
    assert (
        fake_worker.step(sequence_id, 0, status="succeeded", entry_id=entry["id"]).status_code
        == 200
    )
    step = fake_worker.step(sequence_id, 1, status="running", similarity={str(entry["id"]): 0.7})
    assert step.status_code == 200, step.text
    child = api.as_worker(
        "POST",
        f"{API}/worker/jobs",
        json={"kind": "align", "parent_id": job_id, "task_id": ip_task["id"]},
        headers={"Idempotency-Key": "align-1"},
    )
    assert child.status_code == 201, child.text

    response = api.as_user("POST", f"{API}/sequences/{sequence_id}/cancel")
    assert response.status_code == 202, response.text
    assert response.json()["status"] == "cancelled"

    sequence = get_sequence(api, sequence_id)
    assert sequence["status"] == "cancelled"
    assert sequence["finished_at"] is not None
    assert [s["status"] for s in sequence["steps"]] == ["succeeded", "cancelled", "cancelled"]
    assert sequence["steps"][0]["entry_id"] == entry["id"]
    assert sequence["steps"][1]["similarity"] == {str(entry["id"]): 0.7}
    assert all(s["finished_at"] for s in sequence["steps"])
    for cancelled_job in (job_id, child.json()["id"]):
        job = api.as_user("GET", f"{API}/jobs/{cancelled_job}").json()
        assert job["status"] == "cancelled" and job["cancel_requested"] is True
    assert fake_worker.heartbeat(job_id).json() == {"status": "cancelled", "cancel_requested": True}
    entries = api.as_user("GET", f"{API}/knowledge-bases/{created['knowledge_base_id']}/entries")
    assert [e["id"] for e in entries.json()["items"]] == [entry["id"]]
    problem(fake_worker.step(sequence_id, 2, status="running"), 409)
    problem(api.as_user("POST", f"{API}/sequences/9999/cancel"), 404)


def test_cancel_is_repeatable_and_follows_the_sequence_job(
    api: Any, fake_worker: Any, ip_task: dict
) -> None:
    by_job = submit(api, name="by-job", tasks=[ip_task["id"], ip_task["id"]])
    fake_worker.start(by_job["job_id"])
    align = api.as_worker(
        "POST",
        f"{API}/worker/jobs",
        json={"kind": "align", "parent_id": by_job["job_id"]},
        headers={"Idempotency-Key": "align"},
    ).json()
    # cancelling a child leaves the sequence running
    assert api.as_user("POST", f"{API}/jobs/{align['id']}/cancel").status_code == 202
    assert get_sequence(api, by_job["id"])["status"] == "running"
    # cancelling the sequence's own job cancels the sequence
    assert api.as_user("POST", f"{API}/jobs/{by_job['job_id']}/cancel").status_code == 202
    sequence = get_sequence(api, by_job["id"])
    assert sequence["status"] == "cancelled"
    assert [s["status"] for s in sequence["steps"]] == ["cancelled", "cancelled"]

    twice = submit(api, name="twice", tasks=[ip_task["id"]])
    first = api.as_user("POST", f"{API}/sequences/{twice['id']}/cancel")
    second = api.as_user("POST", f"{API}/sequences/{twice['id']}/cancel")
    assert (first.status_code, second.status_code) == (202, 202)
    assert second.json()["status"] == "cancelled"
    assert second.json()["finished_at"] == first.json()["finished_at"]
    assert ids(api, "/sequences", status="cancelled") == [by_job["id"], twice["id"]]


def test_cancel_a_succeeded_sequence_is_409(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    created = submit(api, tasks=[ip_task["id"]])
    fake_worker.start(created["job_id"])
    fake_worker.step(created["id"], 0, status="succeeded")
    assert fake_worker.succeed(created["job_id"], {"steps": 1}).status_code == 200

    problem(api.as_user("POST", f"{API}/sequences/{created['id']}/cancel"), 409)
    sequence = get_sequence(api, created["id"])
    assert sequence["status"] == "succeeded"
    assert [s["status"] for s in sequence["steps"]] == ["succeeded"]


def test_failed_sequence_job_fails_the_running_step(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    created = submit(api, tasks=[ip_task["id"], ip_task["id"]])
    fake_worker.start(created["job_id"])
    fake_worker.step(created["id"], 0, status="running")
    assert fake_worker.fail(created["job_id"], "boom", phase="transfer").status_code == 200

    sequence = get_sequence(api, created["id"])
    assert sequence["status"] == "failed"
    assert "boom" in sequence["error"]
    assert [s["status"] for s in sequence["steps"]] == ["failed", "cancelled"]
    assert ids(api, "/sequences", status="failed") == [created["id"]]
    problem(api.as_user("POST", f"{API}/sequences/{created['id']}/cancel"), 409)
    assert get_sequence(api, created["id"])["status"] == "failed"


def test_delete_only_when_finished(api: Any, fake_worker: Any, ip_task: dict, problem: Any) -> None:
    created = submit(api, tasks=[ip_task["id"]])
    sequence_id, job_id = created["id"], created["job_id"]
    problem(api.as_user("DELETE", f"{API}/sequences/{sequence_id}"), 409)
    fake_worker.start(job_id)
    align = api.as_worker(
        "POST",
        f"{API}/worker/jobs",
        json={"kind": "align", "parent_id": job_id},
        headers={"Idempotency-Key": "a"},
    ).json()
    fake_worker.start(align["id"])
    run_id = fake_worker.run(align["id"], name="reba", seed=0)
    assert fake_worker.metrics(run_id, "loss", [0, 1], [2.0, 1.0]).status_code == 200
    fake_worker.succeed(align["id"], {})
    entry = fake_worker.entry(
        created["knowledge_base_id"], ip_task["id"], "e", job_id=job_id
    ).json()
    fake_worker.step(sequence_id, 0, status="succeeded", entry_id=entry["id"], job_id=job_id)
    problem(api.as_user("DELETE", f"{API}/sequences/{sequence_id}"), 409)
    assert get_sequence(api, sequence_id)["status"] == "running"
    assert ids(api, "/runs", sequence_id=sequence_id) == [run_id]
    assert ids(api, "/jobs", sequence_id=sequence_id) == [job_id, align["id"]]

    assert fake_worker.succeed(job_id, {}).status_code == 200
    response = api.as_user("DELETE", f"{API}/sequences/{sequence_id}")
    assert response.status_code == 204
    assert response.content == b""

    problem(api.as_user("GET", f"{API}/sequences/{sequence_id}"), 404)
    problem(api.as_user("DELETE", f"{API}/sequences/{sequence_id}"), 404)
    problem(api.as_user("GET", f"{API}/jobs/{job_id}"), 404)
    problem(api.as_user("GET", f"{API}/jobs/{align['id']}"), 404)
    problem(api.as_user("GET", f"{API}/runs/{run_id}"), 404)
    problem(api.as_user("GET", f"{API}/similarity-matrices/{created['similarity_matrix_id']}"), 404)
    assert ids(api, "/jobs", sequence_id=sequence_id) == []
    assert ids(api, "/runs") == []
    assert ids(api, "/sequences") == []
    entries = ids(api, f"/knowledge-bases/{created['knowledge_base_id']}/entries")
    assert entries == [entry["id"]]
    kept = f"{API}/knowledge-bases/{created['knowledge_base_id']}/entries/{entry['id']}"
    assert api.as_user("GET", kept).json()["job_id"] is None
    assert api.as_user("GET", f"{API}/tasks/{ip_task['id']}").status_code == 200


def test_delete_a_cancelled_sequence(api: Any, ip_task: dict) -> None:
    keep = submit(api, name="keep", tasks=[ip_task["id"]])
    gone = submit(api, name="gone", tasks=[ip_task["id"]])
    assert api.as_user("POST", f"{API}/sequences/{gone['id']}/cancel").status_code == 202
    assert api.as_user("DELETE", f"{API}/sequences/{gone['id']}").status_code == 204
    assert ids(api, "/sequences") == [keep["id"]]
    assert ids(api, "/similarity-matrices") == [keep["similarity_matrix_id"]]
    assert ids(api, "/jobs", kind="sequence") == [keep["job_id"]]


def test_idempotency_key_on_sequence_submit(api: Any, ip_task: dict, problem: Any) -> None:
    body = {
        "name": "s",
        "tasks": [ip_task["id"], {"name": "idp", "env_id": "InvertedDoublePendulum-v5"}],
    }
    headers = {"Idempotency-Key": "seq-key"}
    first = api.as_user("POST", f"{API}/sequences", json=body, headers=headers)
    assert first.status_code == 202, first.text
    assert "idempotent-replayed" not in first.headers
    before = snapshot(api)

    again = api.as_user("POST", f"{API}/sequences", json=body, headers=headers)
    assert again.status_code == 202
    assert again.headers["idempotent-replayed"] == "true"
    assert again.json() == first.json()
    assert again.headers["location"] == first.headers["location"]
    assert snapshot(api) == before

    changed = {**body, "seeds": [3]}
    problem(
        api.as_user("POST", f"{API}/sequences", json=changed, headers=headers),
        422,
        "Idempotency-Key",
    )
    assert snapshot(api) == before


def test_sequence_and_matrix_pagination(api: Any, ip_task: dict, problem: Any) -> None:
    created = [submit(api, name=f"s{i}", tasks=[ip_task["id"]]) for i in range(5)]
    sequence_ids = [c["id"] for c in created]
    matrix_ids = [c["similarity_matrix_id"] for c in created]

    assert walk(api, "/sequences", limit=2) == (sequence_ids, 3)
    assert walk(api, "/sequences", limit=5) == (sequence_ids, 1)
    assert walk(api, "/similarity-matrices", limit=2) == (matrix_ids, 3)
    assert walk(api, "/similarity-matrices", limit=4) == (matrix_ids, 2)
    assert ids(api, "/similarity-matrices", sequence_id=sequence_ids[3]) == [matrix_ids[3]]
    default = api.as_user("GET", f"{API}/sequences").json()
    assert [s["id"] for s in default["items"]] == sequence_ids
    assert default["next_cursor"] is None

    for path in ("/sequences", "/similarity-matrices"):
        problem(api.as_user("GET", f"{API}{path}", params={"limit": 0}), 422, "limit")
        problem(api.as_user("GET", f"{API}{path}", params={"limit": 501}), 422, "limit")
        problem(api.as_user("GET", f"{API}{path}", params={"cursor": "x"}), 422, "cursor")


def test_get_unknown_sequence_is_404(api: Any, problem: Any) -> None:
    body = problem(api.as_user("GET", f"{API}/sequences/31337"), 404)
    assert "31337" in body["detail"]


def test_a_step_records_similarity_details_in_its_matrix_row(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    created = submit(api, tasks=[ip_task["id"], ip_task["id"]])
    sequence_id = created["id"]
    fake_worker.start(created["job_id"])
    entry = fake_worker.entry(created["knowledge_base_id"], ip_task["id"], "s-0").json()
    key = str(entry["id"])
    details = {
        "seeds": 2,
        "score_std": 0.02,
        "reference_scores": {"collapse": 0.7, "uniform": 0.3},
        "margin": 0.1,
        "diagnostics": None,
        "collapsed": False,
    }
    # Details without the scores they describe, or for an unscored entry: 422, nothing kept.
    problem(fake_worker.step(sequence_id, 1, similarity_details={key: details}), 422)
    problem(
        fake_worker.step(
            sequence_id, 1, similarity={key: 0.8}, similarity_details={"12345": details}
        ),
        422,
        "similarity_details.12345",
    )
    assert get_sequence(api, sequence_id)["steps"][1]["similarity"] == {}
    response = fake_worker.step(
        sequence_id, 1, status="running", similarity={key: 0.8}, similarity_details={key: details}
    )
    assert response.status_code == 200, response.text
    step = get_sequence(api, sequence_id)["steps"][1]
    read = {**details, "identity_seeds": 0, "dynamics_seeds": 0, "hand_written_seeds": 0}
    assert step["similarity_details"] == {key: read}
    assert get_sequence(api, sequence_id)["steps"][0]["similarity_details"] == {}
    matrix = api.as_user("GET", f"{API}/similarity-matrices/{created['similarity_matrix_id']}")
    assert matrix.json()["details"][1] == [read]
