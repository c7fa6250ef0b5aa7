"""``probe`` of a user's own env module, end to end: service → worker job → task ready."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import gymnasium as gym
import pytest

from tests.workers.core.envs.test_registry import write_env_module
from tests.workers.jobs.test_sequence_job import _as_user, _run_queued
from tests.workers.live_service import LiveService
from workers.settings import WorkerSettings


@pytest.fixture
def user_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[str, str]]:
    """A real module on ``sys.path`` that the operator allows (set before the service starts)."""
    monkeypatch.syspath_prepend(str(tmp_path))
    module, name = write_env_module(tmp_path)
    monkeypatch.setenv("SIMKNOT_ENV_MODULES", module)
    yield module, name
    sys.modules.pop(module, None)
    gym.registry.pop(f"{name}-v0", None)


def test_a_module_env_id_is_probed_by_a_worker(
    user_module: tuple[str, str], service: LiveService, tmp_path: Path
) -> None:
    module, name = user_module
    settings = WorkerSettings(
        data_dir=tmp_path / "worker", api_url=service.url, worker_token=service.worker_token
    )
    with _as_user(service) as user:
        created = user.post("/tasks", json={"name": "mine", "env_id": f"{module}:{name}-v0"})
        assert created.status_code == 201, created.text
        assert _run_queued(user, settings, "probe") == ["succeeded"]
        task = user.get(f"/tasks/{created.json()['id']}").json()
    assert task["status"] == "ready", task
    assert task["spaces"]["observation_space"]["shape"] == [3]
    assert task["spaces"]["max_episode_steps"] == 40
