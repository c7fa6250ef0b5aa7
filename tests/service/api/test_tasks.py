"""``/api/v1/tasks`` over HTTP on both backends: registration, probing, reads, deletes."""

import math
from typing import Any

from tests.service.lists import ids, walk
from tests.service.lists import snapshot as snapshot_of

API = "/api/v1"


def snapshot(api: Any) -> dict[str, list[int]]:
    """The ids of everything a bad task registration could create."""
    return snapshot_of(api, ("/tasks", "/jobs", "/sequences", "/knowledge-bases"))


def register(api: Any, **body: Any) -> dict[str, Any]:
    response = api.as_user("POST", f"{API}/tasks", json={"name": "t", **body})
    assert response.status_code == 201, response.text
    created: dict[str, Any] = response.json()
    assert response.headers["location"] == f"{API}/tasks/{created['id']}"
    return created


GOOD_TASKS = [
    {"name": "ip", "env_id": "InvertedPendulum-v5", "reward": "dense", "threshold": 900.0},
    {"name": "cartpole", "env_id": "CartPole-v1"},
    {"name": "pendulum", "env_id": "Pendulum-v1", "env_kwargs": {"g": 9.81}, "reward": "sparse"},
    {
        "name": "lake",
        "env_id": "FrozenLake-v1",
        "env_kwargs": {"map_name": "8x8", "is_slippery": False},
    },
    # Gymnasium 1.x registers Taxi-v4 only (Taxi-v3 is deprecated, see the 422 cases)
    {"name": "taxi", "env_id": "Taxi-v4"},
]


def test_register_accepts_continuous_and_discrete_ids(api: Any) -> None:
    created = [register(api, **body) for body in GOOD_TASKS]

    for body, task in zip(GOOD_TASKS, created, strict=True):
        assert task["name"] == body["name"]
        assert task["env_id"] == body["env_id"]
        assert task["env_kwargs"] == body.get("env_kwargs", {})
        assert task["reward"] == body.get("reward", "default")
        assert task["threshold"] == body.get("threshold")
        assert task["status"] == "probing"
        assert task["kind"] is None and task["spaces"] is None and task["error"] is None
        assert isinstance(task["probe_job_id"], int)
        job = api.as_user("GET", f"{API}/jobs/{task['probe_job_id']}").json()
        assert job["kind"] == "probe" and job["status"] == "queued"
        assert job["task_id"] == task["id"] and job["queue"] == "probe"
        assert job["spec"]["task"]["env_id"] == body["env_id"]
        assert job["spec"]["task"]["env_kwargs"] == body.get("env_kwargs", {})

    assert len({t["id"] for t in created}) == len(GOOD_TASKS)
    assert len({t["probe_job_id"] for t in created}) == len(GOOD_TASKS)
    assert ids(api, "/tasks") == [t["id"] for t in created]
    assert ids(api, "/jobs", kind="probe") == [t["probe_job_id"] for t in created]
    got = api.as_user("GET", f"{API}/tasks/{created[3]['id']}")
    assert got.status_code == 200
    assert got.json() == created[3]


BAD_TASKS = [
    ({"name": "x", "env_id": "NoSuchEnv-v0"}, "env_id"),
    ({"name": "x", "env_id": "Taxi-v3"}, "env_id"),
    ({"name": "x", "env_id": "no_such_module_xyz:Thing-v0"}, "env_id"),
    ({"name": "x", "env_id": ":CartPole-v1"}, "env_id"),
    ({"name": "x", "env_id": "gymnasium:"}, "env_id"),
    ({"name": "x", "env_id": ""}, "env_id"),
    ({"name": "x"}, "env_id"),
    ({"name": "x", "env_id": "CartPole-v1", "env_kwargs": "8x8"}, "env_kwargs"),
    ({"name": "x", "env_id": "CartPole-v1", "env_kwargs": ["a", 1]}, "env_kwargs"),
    (
        {"name": "x", "env_id": "FrozenLake-v1", "env_kwargs": {"map_name": 8}},
        "env_kwargs.map_name",
    ),
    (
        {"name": "x", "env_id": "FrozenLake-v1", "env_kwargs": {"map_name": ["8x8"]}},
        "env_kwargs.map_name",
    ),
    ({"name": "x", "env_id": "CartPole-v1", "reward": "shaped"}, "reward"),
    ({"name": "x", "env_id": "CartPole-v1", "threshold": "high"}, "threshold"),
    ({"name": "x", "env_id": "CartPole-v1", "threshold": "NaN"}, "threshold"),
    ({"name": "x", "env_id": "CartPole-v1", "threshold": "-Infinity"}, "threshold"),
    ({"name": "x", "env_id": "CartPole-v1", "colour": "red"}, "colour"),
    ({"env_id": "CartPole-v1"}, "name"),
    ({"name": "", "env_id": "CartPole-v1"}, "name"),
    ({"name": "n" * 201, "env_id": "CartPole-v1"}, "name"),
]


def test_bad_registrations_are_422_naming_the_field_and_change_nothing(
    api: Any, problem: Any
) -> None:
    register(api, name="existing", env_id="CartPole-v1")
    before = snapshot(api)

    for body, field in BAD_TASKS:
        response = api.as_user("POST", f"{API}/tasks", json=body)
        problem(response, 422, field)
        assert snapshot(api) == before, body


def test_non_json_numbers_are_422(api: Any, problem: Any) -> None:
    before = snapshot(api)
    for literal in ("NaN", "Infinity", "-Infinity"):
        raw = '{"name": "x", "env_id": "CartPole-v1", "threshold": ' + literal + "}"
        response = api.as_user(
            "POST",
            f"{API}/tasks",
            content=raw.encode(),
            headers={"Content-Type": "application/json"},
        )
        problem(response, 422, "threshold")
        raw = '{"name": "x", "env_id": "Pendulum-v1", "env_kwargs": {"g": ' + literal + "}}"
        response = api.as_user(
            "POST",
            f"{API}/tasks",
            content=raw.encode(),
            headers={"Content-Type": "application/json"},
        )
        problem(response, 422, "env_kwargs")
    assert snapshot(api) == before


def test_deprecated_id_names_its_successor(api: Any, problem: Any) -> None:
    body = problem(
        api.as_user("POST", f"{API}/tasks", json={"name": "x", "env_id": "Taxi-v3"}), 422
    )
    assert "Taxi-v4" in body["detail"]
    assert body["errors"][0]["field"] == "env_id"


def test_probe_makes_a_continuous_task_ready(api: Any, fake_worker: Any, ip_task: dict) -> None:
    response = fake_worker.probe(ip_task["probe_job_id"])
    assert response.status_code == 200, response.text

    task = api.as_user("GET", f"{API}/tasks/{ip_task['id']}").json()
    assert task["status"] == "ready"
    assert task["kind"] == "continuous"
    assert task["error"] is None
    assert task["spaces"]["action_space"] == {
        "kind": "box",
        "shape": [1],
        "low": [-3.0],
        "high": [3.0],
    }
    assert task["spaces"]["observation_space"]["shape"] == [4]
    assert task["spaces"]["max_episode_steps"] == 1000
    assert task["probe_job_id"] == ip_task["probe_job_id"]
    job = api.as_user("GET", f"{API}/jobs/{ip_task['probe_job_id']}").json()
    assert job["status"] == "succeeded" and job["progress"] == 1.0
    assert job["finished_at"] is not None and job["started_at"] is not None


def test_probe_makes_a_discrete_task_ready(api: Any, fake_worker: Any) -> None:
    lake = register(
        api,
        name="lake",
        env_id="FrozenLake-v1",
        env_kwargs={"map_name": "8x8", "is_slippery": False},
    )
    assert fake_worker.probe(lake["probe_job_id"], action_kind="discrete").status_code == 200

    task = api.as_user("GET", f"{API}/tasks/{lake['id']}").json()
    assert task["status"] == "ready"
    assert task["kind"] == "discrete"
    assert task["spaces"]["action_space"] == {"kind": "discrete", "shape": [], "n": 4}
    assert task["spaces"]["observation_space"] == {"kind": "discrete", "shape": [], "n": 16}
    assert task["env_kwargs"] == {"map_name": "8x8", "is_slippery": False}


def test_box_states_with_discrete_actions_are_hybrid(api: Any, fake_worker: Any) -> None:
    cartpole = register(api, name="cp", env_id="CartPole-v1")
    fake_worker.start(cartpole["probe_job_id"])
    result = {
        "observation_space": {"kind": "box", "shape": [4], "low": [None] * 4, "high": [None] * 4},
        "action_space": {"kind": "discrete", "shape": [], "n": 2},
        "max_episode_steps": 500,
    }
    assert fake_worker.succeed(cartpole["probe_job_id"], result).status_code == 200

    task = api.as_user("GET", f"{API}/tasks/{cartpole['id']}").json()
    assert (task["status"], task["kind"]) == ("ready", "hybrid")
    assert task["spaces"]["max_episode_steps"] == 500


def test_probe_result_without_spaces_is_422_and_task_stays_probing(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    job_id = ip_task["probe_job_id"]
    fake_worker.start(job_id)
    problem(fake_worker.succeed(job_id, {"max_episode_steps": 10}), 422, "result.observation_space")

    task = api.as_user("GET", f"{API}/tasks/{ip_task['id']}").json()
    assert task["status"] == "probing" and task["spaces"] is None
    assert api.as_user("GET", f"{API}/jobs/{job_id}").json()["status"] == "running"


def test_failed_probe_makes_the_task_invalid(
    api: Any, fake_worker: Any, ip_task: dict, problem: Any
) -> None:
    job_id = ip_task["probe_job_id"]
    fake_worker.start(job_id)
    failed = fake_worker.fail(job_id, "DependencyNotInstalled: mujoco", phase="probing")
    assert failed.status_code == 200, failed.text
    assert failed.json()["status"] == "failed"

    task = api.as_user("GET", f"{API}/tasks/{ip_task['id']}").json()
    assert task["status"] == "invalid"
    assert task["error"] == "DependencyNotInstalled: mujoco"
    assert task["kind"] is None and task["spaces"] is None
    job = api.as_user("GET", f"{API}/jobs/{job_id}").json()
    assert job["status"] == "failed"
    assert "DependencyNotInstalled: mujoco" in job["error"]
    assert job["phase"] == "probing"

    before = snapshot(api)
    body = problem(
        api.as_user("POST", f"{API}/sequences", json={"name": "s", "tasks": [ip_task["id"]]}),
        422,
        "tasks[0]",
    )
    assert "invalid" in body["detail"]
    train = {"kind": "train", "task_id": ip_task["id"]}
    problem(api.as_user("POST", f"{API}/jobs", json=train), 422, "task_id")
    assert snapshot(api) == before


def test_get_unknown_task_is_404(api: Any, problem: Any) -> None:
    body = problem(api.as_user("GET", f"{API}/tasks/4242"), 404)
    assert "4242" in body["detail"]


def test_delete_task(api: Any, problem: Any) -> None:
    keep = register(api, name="keep", env_id="CartPole-v1")
    gone = register(api, name="gone", env_id="Pendulum-v1")

    response = api.as_user("DELETE", f"{API}/tasks/{gone['id']}")
    assert response.status_code == 204
    assert response.content == b""
    problem(api.as_user("GET", f"{API}/tasks/{gone['id']}"), 404)
    problem(api.as_user("DELETE", f"{API}/tasks/{gone['id']}"), 404)
    assert ids(api, "/tasks") == [keep["id"]]
    probe = api.as_user("GET", f"{API}/jobs/{gone['probe_job_id']}")
    assert probe.status_code == 200
    assert probe.json()["task_id"] is None


def test_delete_task_in_use_is_409(api: Any, fake_worker: Any, ip_task: dict, problem: Any) -> None:
    in_sequence = register(api, name="in-seq", env_id="CartPole-v1")
    created = api.as_user(
        "POST", f"{API}/sequences", json={"name": "s", "tasks": [in_sequence["id"]]}
    )
    assert created.status_code == 202, created.text
    kb = api.as_user("POST", f"{API}/knowledge-bases", json={"name": "kb"}).json()
    assert fake_worker.entry(kb["id"], ip_task["id"], "entry-1").status_code == 201

    for task in (in_sequence, ip_task):
        problem(api.as_user("DELETE", f"{API}/tasks/{task['id']}"), 409)
        assert api.as_user("GET", f"{API}/tasks/{task['id']}").status_code == 200
    assert ids(api, "/tasks") == [ip_task["id"], in_sequence["id"]]


def test_idempotency_key_on_task_create(api: Any, problem: Any) -> None:
    body = {"name": "cp", "env_id": "CartPole-v1", "threshold": 475.0}
    # a refused request does not use up its key
    typo = {**body, "env_id": "CartPole-v9"}
    refused = api.as_user("POST", f"{API}/tasks", json=typo, headers={"Idempotency-Key": "k-1"})
    problem(refused, 422, "env_id")
    first = api.as_user("POST", f"{API}/tasks", json=body, headers={"Idempotency-Key": "k-1"})
    assert first.status_code == 201
    assert "idempotent-replayed" not in first.headers
    before = snapshot(api)

    again = api.as_user("POST", f"{API}/tasks", json=body, headers={"Idempotency-Key": "k-1"})
    assert again.status_code == 201
    assert again.headers["idempotent-replayed"] == "true"
    assert again.json()["id"] == first.json()["id"]
    assert again.json()["probe_job_id"] == first.json()["probe_job_id"]
    assert again.headers["location"] == first.headers["location"]
    assert snapshot(api) == before

    other = {**body, "threshold": 400.0}
    response = api.as_user("POST", f"{API}/tasks", json=other, headers={"Idempotency-Key": "k-1"})
    problem(response, 422, "Idempotency-Key")
    assert snapshot(api) == before

    fresh = api.as_user("POST", f"{API}/tasks", json=body, headers={"Idempotency-Key": "k-2"})
    assert fresh.status_code == 201
    assert fresh.json()["id"] != first.json()["id"]
    assert len(ids(api, "/tasks")) == len(before["/tasks"]) + 1


def test_tasks_pagination(api: Any, problem: Any) -> None:
    created = [register(api, name=f"t{i}", env_id="CartPole-v1")["id"] for i in range(5)]

    seen, pages = walk(api, "/tasks", limit=2)
    assert seen == created
    assert pages == math.ceil(len(created) / 2)
    seen, pages = walk(api, "/tasks", limit=5)
    assert (seen, pages) == (created, 1)

    first = api.as_user("GET", f"{API}/tasks", params={"limit": 3}).json()
    assert [t["id"] for t in first["items"]] == created[:3]
    second = api.as_user(
        "GET", f"{API}/tasks", params={"limit": 3, "cursor": first["next_cursor"]}
    ).json()
    assert [t["id"] for t in second["items"]] == created[3:]
    assert second["next_cursor"] is None
    default = api.as_user("GET", f"{API}/tasks").json()
    assert [t["id"] for t in default["items"]] == created
    assert default["next_cursor"] is None

    problem(api.as_user("GET", f"{API}/tasks", params={"limit": 0}), 422, "limit")
    problem(api.as_user("GET", f"{API}/tasks", params={"limit": 501}), 422, "limit")
    problem(api.as_user("GET", f"{API}/tasks", params={"cursor": "garbage!"}), 422, "cursor")
    assert api.as_user("GET", f"{API}/tasks", params={"limit": 500}).status_code == 200


GRID = {"bins": [6, 6, 1, 1], "low": [-1.0, -1.0, -2.5, -0.5], "high": [1.0, 1.0, 2.5, 0.5]}
DISCRETIZE_FORMS: list[tuple[dict[str, Any], Any]] = [
    ({}, None),
    ({"discretize": None}, None),
    ({"discretize": "seed"}, "seed"),
    ({"discretize": GRID}, {**GRID, "actions": None}),
    ({"discretize": {**GRID, "actions": 5}}, {**GRID, "actions": 5}),
    # integer bounds come back as the floats they are
    (
        {"discretize": {"bins": [2], "low": [-1], "high": [3], "actions": None}},
        {"bins": [2], "low": [-1.0], "high": [3.0], "actions": None},
    ),
]


def test_discretize_round_trips_and_reaches_the_worker(api: Any, fake_worker: Any) -> None:
    created = []
    for extra, expected in DISCRETIZE_FORMS:
        task = register(api, name="d", env_id="MountainCar-v0", **extra)
        assert task["discretize"] == expected, extra
        created.append((task, expected))

    listed = {t["id"]: t for t in api.as_user("GET", f"{API}/tasks").json()["items"]}
    for task, expected in created:
        got = api.as_user("GET", f"{API}/tasks/{task['id']}")
        assert got.status_code == 200 and got.json() == task
        assert listed[task["id"]]["discretize"] == expected
        # workers read tasks with their own token, and get the task in every job's spec
        as_worker = api.as_worker("GET", f"{API}/tasks/{task['id']}")
        assert as_worker.json()["discretize"] == expected
        job = api.as_user("GET", f"{API}/jobs/{task['probe_job_id']}").json()
        assert job["spec"]["task"]["discretize"] == expected
    claimed = fake_worker.start(created[3][0]["probe_job_id"])
    assert claimed["job"]["spec"]["task"]["discretize"] == {**GRID, "actions": None}

    # a train job (and so every job built from the task) carries it too
    seed_task = created[2][0]
    train = api.as_user("POST", f"{API}/jobs", json={"kind": "train", "task_id": seed_task["id"]})
    assert train.status_code == 202, train.text
    assert train.json()["spec"]["task"]["discretize"] == "seed"


def _grid(**changes: Any) -> dict[str, Any]:
    return {**GRID, **changes}


BAD_DISCRETIZE: list[Any] = [
    "Seed",
    "table-4.1",
    "",
    True,
    1,
    4.5,
    [6, 6],
    {},
    {"bins": [6], "low": [0.0]},
    _grid(colour="red"),
    _grid(bins=[6, 6, 1]),
    _grid(low=[-1.0]),
    _grid(bins=[], low=[], high=[]),
    _grid(bins=[0, 6, 1, 1]),
    _grid(bins=[-3, 6, 1, 1]),
    _grid(bins=[True, 6, 1, 1]),
    _grid(bins=[6.0, 6, 1, 1]),
    _grid(bins=["6", 6, 1, 1]),
    _grid(bins=6),
    _grid(low=[1.0, -1.0, -2.5, -0.5]),
    _grid(low=[1.0, 1.0, 2.5, 0.5]),
    _grid(low=["-1", -1.0, -2.5, -0.5]),
    _grid(high=[None, 1.0, 2.5, 0.5]),
    _grid(high=[True, 1.0, 2.5, 0.5]),
    _grid(actions=1),
    _grid(actions=0),
    _grid(actions=True),
    _grid(actions=3.0),
    _grid(actions="3"),
    {"bins": [1] * 33, "low": [0.0] * 33, "high": [1.0] * 33},
    {"bins": [10, 10, 10, 10, 10, 10, 10, 10], "low": [0.0] * 8, "high": [1.0] * 8},
]


def test_bad_discretize_is_422_naming_it_and_changes_nothing(api: Any, problem: Any) -> None:
    # the largest grid allowed is fine
    limit = {"bins": [10] * 7, "low": [0.0] * 7, "high": [1.0] * 7}
    assert register(api, env_id="CartPole-v1", discretize=limit)["discretize"]["bins"] == [10] * 7
    before = snapshot(api)

    for value in BAD_DISCRETIZE:
        body = {"name": "x", "env_id": "MountainCar-v0", "discretize": value}
        body_out = problem(api.as_user("POST", f"{API}/tasks", json=body), 422, "discretize")
        fields = [e["field"] for e in body_out["errors"]]
        assert fields and all(f.startswith("discretize") for f in fields), (value, fields)
        assert snapshot(api) == before, value

    for literal in ("NaN", "Infinity", "-Infinity"):
        raw = (
            '{"name": "x", "env_id": "MountainCar-v0", "discretize": '
            '{"bins": [2], "low": [' + literal + '], "high": [1.0]}}'
        )
        response = api.as_user(
            "POST",
            f"{API}/tasks",
            content=raw.encode(),
            headers={"Content-Type": "application/json"},
        )
        problem(response, 422, "discretize.low[0]")
    assert snapshot(api) == before


def test_bad_discretize_names_the_variable(api: Any, problem: Any) -> None:
    cases = [
        (_grid(bins=[6, 0, 1, 1]), "discretize.bins[1]"),
        (_grid(high=[1.0, 1.0, "x", 0.5]), "discretize.high[2]"),
        (_grid(actions=1), "discretize.actions"),
        (_grid(extra=1), "discretize.extra"),
    ]
    for value, field in cases:
        body = {"name": "x", "env_id": "MountainCar-v0", "discretize": value}
        response = problem(api.as_user("POST", f"{API}/tasks", json=body), 422)
        assert [e["field"] for e in response["errors"]] == [field]
    body = {"name": "x", "env_id": "MountainCar-v0", "discretize": _grid(low=[1.0, 0, 0, 0])}
    response = problem(api.as_user("POST", f"{API}/tasks", json=body), 422, "discretize")
    assert "low[0]" in response["detail"] and "high[0]" in response["detail"]


def test_idempotency_key_tells_discretizations_apart(api: Any, problem: Any) -> None:
    body = {"name": "mc", "env_id": "MountainCar-v0", "discretize": "seed"}
    headers = {"Idempotency-Key": "d-1"}
    first = api.as_user("POST", f"{API}/tasks", json=body, headers=headers)
    assert first.status_code == 201, first.text
    again = api.as_user("POST", f"{API}/tasks", json=body, headers=headers)
    assert again.headers["idempotent-replayed"] == "true"
    assert again.json() == first.json()
    before = snapshot(api)
    for other in (None, GRID):
        response = api.as_user(
            "POST", f"{API}/tasks", json={**body, "discretize": other}, headers=headers
        )
        problem(response, 422, "Idempotency-Key")
    assert snapshot(api) == before
