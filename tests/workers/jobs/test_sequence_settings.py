"""The ``sequence`` handler's own part: its spec becomes the core's settings, or nothing runs.

The loop itself over the service's ports is ``test_sequence_job.py`` (a live service).
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pydantic
import pytest

from contract.specs import SequenceSpec
from tests.workers.jobs.fake_client import fake_run
from workers.core.lifelong import LifelongSettings
from workers.jobs.sequence import sequence_job, settings_of

IP = {"id": 1, "name": "ip", "env_id": "InvertedPendulum-v5", "reward": "dense"}


def test_every_option_of_the_spec_reaches_the_core_settings() -> None:
    spec = SequenceSpec(
        sequence_id=4, knowledge_base_id=2, tasks=[IP], seeds=[0, 1], method="sac",
        budget={"profile": "smoke", "total_steps": 600}, baseline=False, guard=False,
        discrete_similarity="action", concurrent_baseline=False, reuse_baselines=False,
    )  # fmt: skip
    settings = settings_of(spec)
    assert settings.seeds == (0, 1) and settings.method == "sac"
    assert settings.budget == {"profile": "smoke", "total_steps": 600}
    assert (settings.baseline, settings.guard) == (False, False)
    assert settings.discrete_similarity == "action"
    assert (settings.concurrent_baseline, settings.reuse_baselines) == (False, False)
    # Every setting a user chooses is in the spec; sample_ahead is the process's own choice.
    chosen = {f.name for f in fields(LifelongSettings)} - {"sample_ahead"}
    assert chosen <= set(SequenceSpec.model_fields)
    assert settings.sample_ahead is None


def test_the_defaults_agree_with_the_cores() -> None:
    settings = settings_of(SequenceSpec(sequence_id=4, knowledge_base_id=2, tasks=[IP], seeds=[0]))
    core = LifelongSettings(seeds=(0,))
    for field in fields(LifelongSettings):
        assert getattr(settings, field.name) == getattr(core, field.name), field.name


def test_a_sequence_without_tasks_fails_before_any_request(tmp_path: Path) -> None:
    spec = {"kind": "sequence", "sequence_id": 4, "knowledge_base_id": 2, "tasks": [],
            "seeds": [0]}  # fmt: skip
    run, client = fake_run(spec, tmp_path)
    with pytest.raises(pydantic.ValidationError):
        sequence_job(run)
    assert client.calls == []
