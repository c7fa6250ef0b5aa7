"""What the service and the workers must agree on, checked with both imported."""

from __future__ import annotations

import dataclasses
from typing import get_args

from contract.budgets import TRANSFER_MODES as CONTRACT_TRANSFER_MODES
from contract.similarity import ReferenceName
from contract.specs import SPEC_MODELS, SequenceOptions
from contract.specs import Method as ContractMethod
from service.jobs.kinds import JOB_KINDS, TASK_NAMES
from service.schemas.budgets import (
    BUDGET_FIELDS,
    DEVICE_NAMES,
    DISCRETE_BUDGET_FIELDS,
    PROFILES,
    REBA_VARIANTS,
    TransferModeName,
)
from service.schemas.sequences import Method, SequenceCreate
from service.schemas.tasks import Reward
from workers.celery_app import handlers
from workers.core.envs import REWARD_VARIANTS
from workers.core.lifelong import LifelongSettings
from workers.core.methods import METHODS
from workers.core.nn.device import DEVICE_NAMES as WORKER_DEVICE_NAMES
from workers.core.reba.config import VARIANTS
from workers.core.tabular.budget import PROFILES as TABULAR_PROFILES
from workers.core.tabular.budget import TabularBudget
from workers.core.transfer.budget import PROFILES as WORKER_PROFILES
from workers.core.transfer.budget import TransferBudget
from workers.core.transfer.candidates import CANDIDATES
from workers.core.transfer.mode_names import TRANSFER_MODES
from workers.core.transfer.simknot import METHODS as SAC_METHODS


def test_budget_fields_match_the_transfer_budget() -> None:
    fields = {f.name for f in dataclasses.fields(TransferBudget)}
    others = {
        "profile",
        "reba_variant",
        "identity_candidate",
        "dynamics_map",
        "hand_written_maps",
        "device",
        "transfer_mode",
    }
    assert fields - others - {"bc_weight"} == BUDGET_FIELDS
    assert CONTRACT_TRANSFER_MODES == TRANSFER_MODES == get_args(TransferModeName)
    assert REBA_VARIANTS == VARIANTS
    assert DEVICE_NAMES == WORKER_DEVICE_NAMES
    assert tuple(PROFILES) == tuple(WORKER_PROFILES)


def test_every_score_a_worker_records_beside_eq_5_12_is_a_reference_the_contract_takes() -> None:
    # the references of workers.core.similarity.references and every candidate map's score
    assert set(get_args(ReferenceName)) == {"collapse", "uniform", "identity", *CANDIDATES}


def test_discrete_budget_fields_match_the_tabular_budget() -> None:
    fields = {f.name for f in dataclasses.fields(TabularBudget)} - {"profile"}
    assert fields == DISCRETE_BUDGET_FIELDS
    assert tuple(PROFILES) == tuple(TABULAR_PROFILES)


def test_methods_and_rewards_match_the_core() -> None:
    assert set(get_args(Method)) == set(METHODS) == {*SAC_METHODS, "apgt"}
    assert get_args(Method) == get_args(ContractMethod)
    assert set(get_args(Reward)) == set(REWARD_VARIANTS)


def test_every_job_kind_has_a_task_name() -> None:
    assert set(TASK_NAMES) == set(JOB_KINDS)
    assert all(name == f"simknot.{kind}" for kind, name in TASK_NAMES.items())


def test_every_job_kind_has_a_spec_model_and_a_handler() -> None:
    assert set(SPEC_MODELS) == set(JOB_KINDS) == set(handlers())


def test_sequence_defaults_are_the_same_in_the_api_the_contract_and_the_core() -> None:
    core = LifelongSettings()
    contract = SequenceOptions()
    api = SequenceCreate.model_fields
    names = ("method", "budget", "baseline", "guard", "discrete_similarity",
             "concurrent_baseline", "reuse_baselines")  # fmt: skip
    for name in names:
        assert getattr(core, name) == getattr(contract, name) == api[name].default, name
