"""Issue #13's hostile inputs, on both backends: each is a 4xx problem and changes nothing.

Deep JSON, NUL characters, ids and counts out of range, env ids that would import code in the
API, env kwargs an env does not take, and an idempotent replay after a delete.
"""

from __future__ import annotations

import base64
import json
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

from tests.service.lists import snapshot

API = "/api/v1"


def nested(depth: int) -> str:
    """A JSON object ``{"a": {"a": ... {}}}`` ``depth`` levels deep, as text (no recursion)."""
    return '{"a":' * depth + "{}" + "}" * depth


def post_raw(api: Any, path: str, text: str, as_worker: bool = False) -> Any:
    send = api.as_worker if as_worker else api.as_user
    return send("POST", f"{API}{path}", content=text, headers={"Content-Type": "application/json"})


@pytest.mark.parametrize("depth", [33, 254, 255, 256, 300])
def test_deep_env_kwargs_are_422_and_the_job_list_stays_readable(
    api: Any, problem: Any, depth: int
) -> None:
    before = snapshot(api)
    body = '{"name": "deep", "env_id": "Pendulum-v1", "env_kwargs": ' + nested(depth) + "}"
    response = post_raw(api, "/tasks", body)
    detail = problem(response, 422)["errors"][0]
    assert detail["field"].startswith("env_kwargs.a.a"), detail
    assert "deeper than 32" in detail["message"]
    assert snapshot(api) == before
    for path in ("/jobs", "/tasks"):
        assert api.as_user("GET", f"{API}{path}").status_code == 200


def test_json_too_deep_for_the_parser_is_a_4xx_problem(api: Any, problem: Any) -> None:
    before = snapshot(api)
    body = '{"name": "deep", "env_id": "Pendulum-v1", "env_kwargs": ' + nested(50_000) + "}"
    response = post_raw(api, "/tasks", body)
    assert 400 <= response.status_code < 500, response.text
    problem(response, response.status_code)
    assert snapshot(api) == before


def test_a_body_32_levels_deep_is_accepted(api: Any, problem: Any, running_job: int) -> None:
    def run(config_depth: int) -> Any:
        head = f'{{"job_id": {running_job}, "name": "deep", "seed": 0, "config": '
        return post_raw(api, "/worker/runs", head + nested(config_depth) + "}", as_worker=True)

    problem(run(32), 422, "config")  # the innermost object is the body's 33rd level
    created = run(31)
    assert created.status_code == 201, created.text
    assert api.as_user("GET", f"{API}/runs/{created.json()['id']}").status_code == 200


def test_a_deep_worker_result_is_refused_before_the_job_changes(
    api: Any, fake_worker: Any, problem: Any, running_job: int
) -> None:
    def state() -> dict[str, Any]:
        job: dict[str, Any] = api.as_user("GET", f"{API}/jobs/{running_job}").json()
        job.pop("heartbeat_age_seconds")  # grows between two reads
        return job

    job = state()
    response = post_raw(
        api,
        f"/worker/jobs/{running_job}/succeed",
        '{"result": ' + nested(40) + "}",
        as_worker=True,
    )
    problem(response, 422, None)
    assert state() == job
    assert api.as_user("GET", f"{API}/jobs").status_code == 200
    assert fake_worker.succeed(running_job, {"ok": 1}).status_code == 200


NUL_BODIES = [
    ("/tasks", {"name": "x\x00y", "env_id": "CartPole-v1"}, "name"),
    ("/tasks", {"name": "x", "env_id": "Pendulum-v1", "env_kwargs": {"g\x00": 1.0}}, "env_kwargs"),
    ("/tasks", {"name": "x", "env_id": "FrozenLake-v1", "env_kwargs": {"map_name": "4\x00"}},
     "env_kwargs.map_name"),
    ("/knowledge-bases", {"name": "kb\x00"}, "name"),
]  # fmt: skip


@pytest.mark.parametrize(("path", "body", "field"), NUL_BODIES)
def test_nul_characters_are_422(
    api: Any, problem: Any, path: str, body: dict[str, Any], field: str
) -> None:
    before = snapshot(api)
    problem(api.as_user("POST", f"{API}{path}", json=body), 422, field)
    assert snapshot(api) == before


def _cursor(after: Any) -> str:
    raw = json.dumps({"after": after}).encode()
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


OUT_OF_RANGE_READS = [
    ("/jobs/9223372036854775808", None, "job_id"),
    ("/tasks/2147483648", None, "task_id"),
    ("/tasks/0", None, "task_id"),
    ("/knowledge-bases/2147483648/entries/1", None, "knowledge_base_id"),
    ("/sequences/99999999999999999999", None, "sequence_id"),
    ("/jobs", {"sequence_id": 10**30}, "sequence_id"),
    ("/jobs", {"parent_id": 2**31}, "parent_id"),
    ("/tasks", {"cursor": _cursor(10**30)}, "cursor"),
    ("/tasks", {"cursor": _cursor(-1)}, "cursor"),
    ("/tasks", {"cursor": _cursor(1e30)}, "cursor"),
]


@pytest.mark.parametrize(("path", "params", "field"), OUT_OF_RANGE_READS)
def test_ids_out_of_range_are_422(
    api: Any, problem: Any, path: str, params: dict[str, Any] | None, field: str
) -> None:
    problem(api.as_user("GET", f"{API}{path}", params=params), 422, field)


def test_ids_and_counts_out_of_range_in_bodies_are_422(
    api: Any, problem: Any, ip_task: dict[str, Any]
) -> None:
    task = ip_task["id"]
    bodies = [
        ({"kind": "train", "task_id": 2**31}, "task_id"),
        ({"kind": "train", "task_id": 2**63}, "task_id"),
        ({"kind": "train", "task_id": task, "steps": 10**12}, "steps"),
        ({"kind": "train", "task_id": task, "seeds": [1, 1]}, "seeds"),
        ({"kind": "train", "task_id": task, "seeds": [2**31]}, "seeds[0]"),
        ({"kind": "train", "task_id": task, "budget": {"total_steps": 10**12}}, "budget"),
        ({"kind": "train", "task_id": task, "budget": {"eval_every": -1}}, "budget"),
        (
            {"kind": "train", "task_id": task, "budget": {"discrete": {"episodes": 10**12}}},
            "budget",
        ),
    ]
    before = snapshot(api)
    for body, field in bodies:
        problem(api.as_user("POST", f"{API}/jobs", json=body), 422, field)
    assert snapshot(api) == before


def test_worker_counts_out_of_range_are_422(api: Any, problem: Any, run_id: int) -> None:
    too_big_step = {"series": [{"key": "r", "steps": [2**62], "values": [1.0]}]}
    response = api.as_worker("POST", f"{API}/worker/runs/{run_id}/metrics", json=too_big_step)
    problem(response, 422, "series[0].steps[0]")
    artifact = {"kind": "other", "filename": "f.bin", "size_bytes": 2**60}
    response = api.as_worker(
        "POST", f"{API}/worker/artifacts", json=artifact, headers={"Idempotency-Key": "big"}
    )
    problem(response, 422, "size_bytes")


def test_env_ids_import_nothing_in_the_api(
    api: Any, problem: Any, capfd: pytest.CaptureFixture[str]
) -> None:
    imported = set(sys.modules)
    before = snapshot(api)
    for env_id in ("this.x:X-v0", "unittest.__main__.x:X-v0", "antigravity:Fly-v0", "os:X-v0"):
        body = problem(
            api.as_user("POST", f"{API}/tasks", json={"name": "x", "env_id": env_id}), 422
        )
        assert "SIMKNOT_ENV_MODULES" in body["detail"], body
    assert snapshot(api) == before
    assert "Beautiful is better than ugly" not in capfd.readouterr().out
    assert not {"this", "antigravity", "unittest.__main__"} & (set(sys.modules) - imported)


def test_a_gymnasium_module_id_names_the_registered_id(api: Any, problem: Any) -> None:
    body = {"name": "x", "env_id": "gymnasium.envs.classic_control:CartPole-v1"}
    detail = problem(api.as_user("POST", f"{API}/tasks", json=body), 422, "env_id")["detail"]
    assert "use env_id 'CartPole-v1'" in detail


def test_an_allowed_module_id_is_registered(
    api_with: Any, problem: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    package = tmp_path / "site" / "simknot_test_envs"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text(
        textwrap.dedent(
            """
            raise RuntimeError("the API must not import an env module")
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    api = api_with(env_modules="simknot_test_envs")
    body = {"name": "mine", "env_id": "simknot_test_envs.grid:Grid-v0", "env_kwargs": {"n": 3}}
    response = api.as_user("POST", f"{API}/tasks", json=body)
    assert response.status_code == 201, response.text
    assert "simknot_test_envs" not in sys.modules
    body = {"name": "x", "env_id": "simknot_other_envs:Grid-v0"}
    problem(api.as_user("POST", f"{API}/tasks", json=body), 422, "env_id")


BAD_KWARGS = [
    ("Hopper-v5", {"xml_file": "/etc/passwd"}, "env_kwargs.xml_file"),
    ("Pendulum-v1", {"render_mode": "human"}, "env_kwargs.render_mode"),
    ("Pendulum-v1", {"max_episode_steps": 1_000_000_000_000}, "env_kwargs.max_episode_steps"),
    ("Pendulum-v1", {"max_episode_steps": 0}, "env_kwargs.max_episode_steps"),
    ("Pendulum-v1", {"max_episode_steps": 10.5}, "env_kwargs.max_episode_steps"),
    ("Pendulum-v1", {"disable_env_checker": True}, "env_kwargs.disable_env_checker"),
    ("Pendulum-v1", {"gravity": 9.81}, "env_kwargs.gravity"),
    ("FrozenLake-v1", {"is_slippery": "yes"}, "env_kwargs.is_slippery"),
    ("HalfCheetah-v5", {"frame_skip": 1_000_000}, "env_kwargs.frame_skip"),
    ("HalfCheetah-v5", {"frame_skip": 2.5}, "env_kwargs.frame_skip"),
    ("Hopper-v5", {"camera_id": 0}, "env_kwargs.camera_id"),
    ("InvertedPendulum-v4", {"reset_noise_scale": 0.1}, "env_kwargs.reset_noise_scale"),
]


@pytest.mark.parametrize(("env_id", "env_kwargs", "field"), BAD_KWARGS)
def test_env_kwargs_an_env_does_not_take_are_422(
    api: Any, problem: Any, env_id: str, env_kwargs: dict[str, Any], field: str
) -> None:
    before = snapshot(api)
    body = {"name": "x", "env_id": env_id, "env_kwargs": env_kwargs}
    problem(api.as_user("POST", f"{API}/tasks", json=body), 422, field)
    assert snapshot(api) == before


GOOD_KWARGS = [
    ("Pendulum-v1", {"g": 9.81, "max_episode_steps": 500}),
    ("HalfCheetah-v5", {"forward_reward_weight": 2, "frame_skip": 4}),
    ("Hopper-v5", {"healthy_z_range": [0.5, 2.0], "terminate_when_unhealthy": False}),
    ("FrozenLake-v1", {"desc": ["SF", "FG"], "is_slippery": False}),
]


@pytest.mark.parametrize(("env_id", "env_kwargs"), GOOD_KWARGS)
def test_env_kwargs_an_env_takes_are_accepted(
    api: Any, env_id: str, env_kwargs: dict[str, Any]
) -> None:
    body = {"name": "x", "env_id": env_id, "env_kwargs": env_kwargs}
    response = api.as_user("POST", f"{API}/tasks", json=body)
    assert response.status_code == 201, response.text
    assert response.json()["env_kwargs"] == env_kwargs


def test_a_replay_after_a_delete_is_409_and_ids_are_not_reused(api: Any, problem: Any) -> None:
    body = {"name": "keyed", "env_id": "CartPole-v1"}
    headers = {"Idempotency-Key": "make-one"}
    first = api.as_user("POST", f"{API}/tasks", json=body, headers=headers)
    assert first.status_code == 201
    replay = api.as_user("POST", f"{API}/tasks", json=body, headers=headers)
    assert replay.json()["id"] == first.json()["id"]
    probe = first.json()["probe_job_id"]
    api.as_user("POST", f"{API}/jobs/{probe}/cancel")
    assert api.as_user("DELETE", f"{API}/tasks/{first.json()['id']}").status_code == 204

    other = api.as_user("POST", f"{API}/tasks", json={"name": "other", "env_id": "CartPole-v1"})
    assert other.json()["id"] > first.json()["id"]
    problem(api.as_user("POST", f"{API}/tasks", json=body, headers=headers), 409)


def test_nul_in_query_and_path_strings_is_a_4xx(api: Any, run_id: int, sequence: Any) -> None:
    reads = [
        (f"{API}/runs/{run_id}/metrics", {"key": "episode\x00return"}),
        (f"{API}/sequences/{sequence['id']}/figures/a%00b.png", None),
        (f"{API}/jobs", {"status": "run\x00ning"}),
    ]
    for path, params in reads:
        response = api.as_user("GET", path, params=params)
        assert 400 <= response.status_code < 500, (path, response.text)
        assert response.headers["content-type"].startswith("application/problem+json")
