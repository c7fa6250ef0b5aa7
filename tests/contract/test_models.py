"""Every model of the contract: a full instance round-trips through JSON, and its rules refuse.

The service writes these bodies and specs and the workers read them (or the other way round),
each side with its own copy of nothing but this package. Each model below has one instance
with every field set; a model added to the contract without one fails
``test_every_model_has_an_instance_here``.
"""

from __future__ import annotations

import inspect
from typing import Any

import pydantic
import pytest

import contract.baselines
import contract.similarity
import contract.specs
import contract.worker
from contract.baselines import BaselineCreate
from contract.common import Input
from contract.similarity import AlignmentDiagnostics, CellDetails, SpaceDiagnostics
from contract.specs import (
    AlignSpec,
    ProbeSpec,
    SequenceSpec,
    Spec,
    TaskRecord,
    TrainSpec,
    TransferMatrixSpec,
    TransferSpec,
)
from contract.worker import (
    ArtifactCreate,
    ChildJobCreate,
    EntryCreate,
    Heartbeat,
    JobFail,
    JobStart,
    JobSucceed,
    MetricBatch,
    MetricSeriesBatch,
    RunCreate,
    StepUpdate,
)

TASK = TaskRecord(
    id=3,
    name="hopper",
    env_id="Hopper-v5",
    env_kwargs={"frame_skip": 4},
    reward="default",
    threshold=1000.0,
    discretize={"bins": 5},
)
SPACE = SpaceDiagnostics(
    reconstruction_ratio=0.2, mapped_spread=0.9, code_cosine=0.3, collapsed=False
)
DETAILS = CellDetails(
    seeds=3,
    score_std=0.01,
    reference_scores={"collapse": 0.7, "hand_written": 0.8},
    margin=0.1,
    diagnostics=AlignmentDiagnostics(states=SPACE, actions=SPACE),
    collapsed=False,
    identity_seeds=1,
    dynamics_seeds=1,
    hand_written_seeds=1,
)
SERIES = MetricSeriesBatch(key="episode_return", steps=[0, 10], values=[1.5, -2.0])
INSTANCES: list[pydantic.BaseModel] = [
    TASK,
    ProbeSpec(task=TASK, task_id=3),
    TrainSpec(
        task=TASK,
        task_id=3,
        seeds=[0, 1],
        budget={"profile": "smoke"},
        steps=500,
        knowledge_base_id=2,
    ),
    AlignSpec(
        task=TASK,
        task_id=3,
        knowledge_base_id=2,
        entry_id=5,
        seeds=[0],
        budget="cpu",
        targets={"0": 9},
    ),
    TransferSpec(
        task=TASK,
        task_id=3,
        knowledge_base_id=2,
        seeds=[1],
        method="simknot-lss",
        budget={"profile": "cpu", "transfer_mode": "seed"},
        source_entry_id=5,
        discrete_similarity="action",
    ),
    TransferMatrixSpec(
        targets=[TASK], knowledge_base_id=2, seeds=[0, 1], budget="smoke", task_ids=[3]
    ),
    SequenceSpec(
        method="simknot",
        budget="smoke",
        baseline=False,
        guard=True,
        discrete_similarity="state",
        concurrent_baseline=True,
        reuse_baselines=False,
        sequence_id=4,
        knowledge_base_id=2,
        similarity_matrix_id=6,
        tasks=[TASK],
        seeds=[0],
    ),
    JobStart(worker="celery@a"),
    Heartbeat(worker="celery@a", progress=0.5, phase="training"),
    JobSucceed(result={"entry_id": 4, "curves": [[1.0, 2.0]]}, worker="celery@a"),
    JobFail(error="the env would not build", worker="celery@a", phase="probing"),
    ChildJobCreate(kind="align", parent_id=8, spec={"kind": "align"}, task_id=3, queue="gpu"),
    RunCreate(job_id=8, name="transfer", seed=2, config={"budget": "cpu"}, info={"git": "x"}),
    SERIES,
    MetricBatch(series=[SERIES]),
    ArtifactCreate(
        kind="dataset",
        filename="dataset.npz",
        media_type="application/zip",
        uri="s3://bucket/x",
        size_bytes=12,
        sha256="0" * 64,
        metadata={"seed": 1},
        job_id=8,
    ),
    EntryCreate(
        task_id=3,
        kind="continuous",
        n_transitions=100,
        final_return=12.5,
        policy_artifact_id=1,
        dataset_artifact_id=2,
        job_id=8,
        metadata={"a": 1},
    ),
    StepUpdate(
        status="running",
        phase="transfer",
        job_id=8,
        source_entry_id=5,
        entry_id=6,
        similarity={"5": 0.8},
        similarity_details={"5": DETAILS},
        total_reward_ratio=0.3,
        metrics={"transfer_mode": "warm-start"},
        error=None,
    ),
    BaselineCreate(
        inputs={"env_id": "Hopper-v5"},
        steps=[0, 10],
        curves=[[1.0, 2.0]],
        origin={"sequence_id": 4},
    ),
    SPACE,
    AlignmentDiagnostics(states=SPACE, actions=SPACE),
    DETAILS,
]


def _contract_models() -> set[type[pydantic.BaseModel]]:
    modules = (contract.specs, contract.worker, contract.baselines, contract.similarity)
    return {
        value
        for module in modules
        for value in vars(module).values()
        if inspect.isclass(value)
        and issubclass(value, Input | Spec)
        and value not in (Input, Spec)
        and value.__module__ == module.__name__
        and not value.__name__.endswith("Options")  # SequenceSpec's base, as a whole below
    }


def test_every_model_has_an_instance_here() -> None:
    assert _contract_models() <= {type(instance) for instance in INSTANCES}


@pytest.mark.parametrize("instance", INSTANCES, ids=lambda i: type(i).__name__)
def test_a_full_instance_round_trips_through_json(instance: pydantic.BaseModel) -> None:
    model = type(instance)
    assert model.model_validate_json(instance.model_dump_json()) == instance
    assert model.model_validate(instance.model_dump(mode="json")) == instance
    assert set(model.model_fields) - instance.model_fields_set <= {"kind"}  # every field set


REFUSED: list[tuple[type[pydantic.BaseModel], dict[str, Any], str]] = [
    (MetricSeriesBatch, {"key": "k", "steps": [0, 1], "values": [1.0]}, "differ in length"),
    (MetricSeriesBatch, {"key": "k", "steps": [1, 1], "values": [1.0, 2.0]}, "distinct"),
    (MetricSeriesBatch, {"key": "k", "steps": [0], "values": [float("nan")]}, "NaN and infinities"),
    (BaselineCreate, {"inputs": {}, "steps": [10, 0], "curves": [[1.0, 2.0]]}, "increasing"),
    (BaselineCreate, {"inputs": {}, "steps": [0, 10], "curves": [[1.0]]}, "one value per step"),
    (
        SequenceSpec,
        {
            "method": "apgt",
            "guard": True,
            "sequence_id": 1,
            "knowledge_base_id": 1,
            "tasks": [TASK.model_dump()],
            "seeds": [0],
        },
        "apgt computes none",
    ),
    (TrainSpec, {"task": TASK.model_dump(), "seeds": [0], "stesp": 10}, "Extra inputs"),
    (JobStart, {"worker": "w", "extra": 1}, "Extra inputs"),
    (CellDetails, {**DETAILS.model_dump(), "reference_scores": {"mystery": 0.5}}, "mystery"),
    (ArtifactCreate, {"kind": "dataset", "filename": "../escape"}, "pattern"),
]


@pytest.mark.parametrize(("model", "values", "message"), REFUSED, ids=[r[2] for r in REFUSED])
def test_each_rule_refuses_what_it_is_for(
    model: type[pydantic.BaseModel], values: dict[str, Any], message: str
) -> None:
    with pytest.raises(pydantic.ValidationError, match=message):
        model.model_validate(values)
