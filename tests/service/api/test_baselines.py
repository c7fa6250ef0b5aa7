"""``/api/v1/baselines``: workers keep scratch baselines under the key of their inputs."""

from __future__ import annotations

import json
from typing import Any

import pytest

from contract.baselines import baseline_key
from tests.service.conftest import Api, assert_problem

API = "/api/v1"


def _inputs(env_id: str = "InvertedPendulum-v5", seeds: tuple[int, ...] = (0, 1)) -> dict[str, Any]:
    return {
        "task": {"env_id": env_id, "env_kwargs": {}, "reward": "dense"},
        "seeds": list(seeds), "budget": {"total_steps": 1000}, "sac": {"lr": 0.001},
        "code_version": "abc", "packages": {"torch": "2.13.0"},
    }  # fmt: skip


def _body(inputs: dict[str, Any] | None = None, **fields: Any) -> dict[str, Any]:
    inputs = inputs or _inputs()
    curves = [[1.0, 2.0, 3.0] for _ in inputs["seeds"]]
    return {"inputs": inputs, "steps": [0, 250, 500], "curves": curves,
            "origin": {"sequence_id": 1, "position": 0, "run_ids": [3, 4]}, **fields}  # fmt: skip


def _put(api: Api, body: dict[str, Any], key: str | None = None) -> Any:
    return api.as_worker("PUT", f"{API}/worker/baselines/{key or baseline_key(body['inputs'])}",
                         json=body)  # fmt: skip


def test_a_worker_keeps_a_baseline_and_anyone_reads_it(api: Api) -> None:
    body = _body()
    key = baseline_key(body["inputs"])
    assert api.as_user("GET", f"{API}/baselines/{key}").status_code == 404
    stored = _put(api, body)
    assert stored.status_code == 201, stored.text
    assert stored.headers["location"] == f"/api/v1/baselines/{key}"
    out = stored.json()
    assert (out["key"], out["env_id"], out["seeds"]) == (key, "InvertedPendulum-v5", [0, 1])
    assert out["curves"] == body["curves"] and out["origin"]["run_ids"] == [3, 4]
    again = _put(api, _body(curves=[[9.0, 9.0, 9.0]] * 2))  # the first one stays
    assert again.status_code == 200 and again.json()["curves"] == body["curves"]
    for token in (api.as_user, api.as_worker):
        assert token("GET", f"{API}/baselines/{key}").json() == out


def test_baselines_are_listed_and_filtered_by_environment(api: Api) -> None:
    for env_id, seeds in (("InvertedPendulum-v5", (0,)), ("Hopper-v5", (0,)), ("Hopper-v5", (1,))):
        assert _put(api, _body(_inputs(env_id, seeds))).status_code == 201
    listed = api.as_user("GET", f"{API}/baselines", params={"limit": 2}).json()
    assert len(listed["items"]) == 2 and listed["next_cursor"]
    hopper = api.as_user("GET", f"{API}/baselines", params={"env_id": "Hopper-v5"}).json()
    assert [b["seeds"] for b in hopper["items"]] == [[0], [1]]


def test_a_user_deletes_a_baseline_and_a_worker_cannot(api: Api) -> None:
    body = _body()
    key = baseline_key(body["inputs"])
    _put(api, body)
    assert api.as_worker("DELETE", f"{API}/baselines/{key}").status_code == 403
    assert api.as_user("DELETE", f"{API}/baselines/{key}").status_code == 204
    assert_problem(api.as_user("GET", f"{API}/baselines/{key}"), 404)
    assert_problem(api.as_user("DELETE", f"{API}/baselines/{key}"), 404)


def test_only_workers_keep_baselines(api: Api) -> None:
    body = _body()
    response = api.as_user("PUT", f"{API}/worker/baselines/{baseline_key(body['inputs'])}",
                           json=body)  # fmt: skip
    assert_problem(response, 403)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"steps": [0, 500, 250]}, "steps"),
        ({"steps": [0, 250]}, "curves"),
        ({"curves": [[1.0, 2.0, 3.0]]}, "curves"),  # one row for two seeds
        ({"curves": [[1.0, "2", 3.0]] * 2}, "curves"),
        ({"curves": []}, "curves"),
        ({"extra": 1}, "extra"),
        ({"inputs": {"seeds": [0, 1]}}, "env_id"),
    ],
)
def test_a_malformed_baseline_is_a_422_and_stores_nothing(
    api: Api, change: dict[str, Any], field: str
) -> None:
    body = {**_body(), **change}
    key = baseline_key(body["inputs"])
    assert_problem(_put(api, body, key), 422, field)
    assert api.as_user("GET", f"{API}/baselines").json()["items"] == []


def test_a_key_that_is_not_the_inputs_hash_is_refused(api: Api) -> None:
    body = _body()
    assert_problem(_put(api, body, "0" * 64), 422, "key")
    response = api.as_worker("PUT", f"{API}/worker/baselines/not-a-key", json=body)
    assert_problem(response, 422)
    assert_problem(api.as_user("GET", f"{API}/baselines/{'g' * 64}"), 422)
    assert api.as_user("GET", f"{API}/baselines").json()["items"] == []


def test_non_finite_curves_are_refused(api: Api) -> None:
    raw = '{"inputs": %s, "steps": [0], "curves": [[NaN]]}'
    inputs = _inputs(seeds=(0,))
    response = api.as_worker(
        "PUT", f"{API}/worker/baselines/{baseline_key(inputs)}",
        content=raw % json.dumps(inputs), headers={"content-type": "application/json"},
    )  # fmt: skip
    assert response.status_code in (400, 422)
    assert response.headers["content-type"].startswith("application/problem+json")
