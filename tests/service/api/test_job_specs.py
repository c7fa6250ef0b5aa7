"""Every spec the service writes is a complete instance of its kind's ``contract.specs`` model."""

from __future__ import annotations

from typing import Any

from contract.specs import (
    DEFAULT_BASELINE,
    DEFAULT_BUDGET,
    DEFAULT_DISCRETE_SIMILARITY,
    DEFAULT_GUARD,
    DEFAULT_METHOD,
    SPEC_MODELS,
    SequenceSpec,
    TransferSpec,
)

API = "/api/v1"


def _spec(api: Any, job_id: int) -> dict[str, Any]:
    response = api.as_user("GET", f"{API}/jobs/{job_id}")
    assert response.status_code == 200, response.text
    job: dict[str, Any] = response.json()
    return job


def _submit(api: Any, **body: Any) -> dict[str, Any]:
    response = api.as_user("POST", f"{API}/jobs", json=body)
    assert response.status_code == 202, response.text
    created: dict[str, Any] = response.json()
    return created


def test_every_kind_the_service_writes_parses_as_its_contract_model(
    api: Any, fake_worker: Any, ip_task: dict
) -> None:
    fake_worker.probe(ip_task["probe_job_id"])
    kb = api.as_user("POST", f"{API}/knowledge-bases", json={"name": "kb"}).json()
    entry = fake_worker.entry(kb["id"], ip_task["id"], "specs-entry").json()
    task_id = ip_task["id"]
    jobs = [
        _submit(api, kind="probe", task_id=task_id),
        _submit(api, kind="train", task_id=task_id, knowledge_base_id=kb["id"], seeds=[0]),
        _submit(api, kind="align", task_id=task_id, entry_id=entry["id"], seeds=[0]),
        _submit(api, kind="transfer", task_id=task_id, knowledge_base_id=kb["id"], seeds=[1]),
        _submit(
            api,
            kind="transfer-matrix",
            task_ids=[task_id],
            knowledge_base_id=kb["id"],
            seeds=[0, 1],
        ),
    ]
    sequence = api.as_user("POST", f"{API}/sequences", json={"name": "s", "tasks": [task_id]})
    assert sequence.status_code == 202, sequence.text
    jobs.append(_spec(api, sequence.json()["job_id"]))
    assert {job["kind"] for job in jobs} == set(SPEC_MODELS)
    for job in jobs:
        stored = _spec(api, job["id"])
        parsed = SPEC_MODELS[job["kind"]].model_validate(stored["spec"])  # extra keys refused
        assert parsed.model_dump(mode="json") == stored["spec"], job["kind"]  # complete
    transfer = TransferSpec.model_validate(_spec(api, jobs[3]["id"])["spec"])
    assert (transfer.method, transfer.budget) == (DEFAULT_METHOD, DEFAULT_BUDGET)
    assert transfer.task.id == task_id and transfer.task.env_id == "InvertedPendulum-v5"
    run = SequenceSpec.model_validate(_spec(api, jobs[5]["id"])["spec"])
    defaults = (DEFAULT_BASELINE, DEFAULT_GUARD, DEFAULT_DISCRETE_SIMILARITY)
    assert (run.baseline, run.guard, run.discrete_similarity) == defaults
    assert [t.id for t in run.tasks] == [task_id] and run.seeds == [0]
