"""How a job ends when it is told to stop: cancelled, interrupted by a shutdown, or inline."""

from __future__ import annotations

import threading
import time
from typing import Any, ClassVar

import pytest

from workers.core.stopping import StoppedError
from workers.jobs import runner
from workers.jobs.runner import JobRun, request_shutdown, run_job
from workers.settings import WorkerSettings


class FakeClient:
    """The service as a running job sees it; ``cancel`` makes heartbeats ask for a stop."""

    instances: ClassVar[list[FakeClient]] = []

    def __init__(self, base_url: str, token: str) -> None:
        self.cancel = False
        self.beats = 0
        self.posted: list[str] = []
        FakeClient.instances.append(self)

    def start(self, job_id: int, worker: str) -> dict[str, Any]:
        return {"job": {"id": job_id, "kind": "train", "spec": {}}, "attempt": 1}

    def heartbeat(self, job_id: int, worker: str, progress: float, phase: Any) -> dict[str, Any]:
        self.beats += 1
        return {"cancel_requested": self.cancel}

    def succeed(self, job_id: int, worker: str, result: Any) -> None:
        self.posted.append("succeed")

    def fail(self, job_id: int, worker: str, error: str, phase: Any) -> None:
        self.posted.append("fail")

    def close(self) -> None:
        pass


@pytest.fixture(autouse=True)
def fake_service(monkeypatch: pytest.MonkeyPatch) -> None:
    FakeClient.instances = []
    monkeypatch.setattr(runner, "ServiceClient", FakeClient)
    monkeypatch.setattr(runner, "_shutdown", threading.Event())  # a shutdown stays here


SETTINGS = WorkerSettings(heartbeat_seconds=0.05, worker_token="token")


def until_stopped(run: JobRun) -> dict[str, Any]:
    """A core loop: works until its stop check says so, then has no result to give."""
    deadline = time.monotonic() + 10
    while not run.should_stop():
        assert time.monotonic() < deadline, "never told to stop"
        time.sleep(0.01)
    raise StoppedError("stopped")


def after(seconds: float, action: Any) -> None:
    timer = threading.Timer(seconds, action)
    timer.daemon = True
    timer.start()


def beats_stay_put(client: FakeClient) -> bool:
    before = client.beats
    time.sleep(5 * SETTINGS.heartbeat_seconds)
    return client.beats == before


def test_a_cancel_ends_the_job_cancelled_and_its_heartbeats() -> None:
    after(0.2, lambda: setattr(FakeClient.instances[0], "cancel", True))
    assert run_job(1, until_stopped, SETTINGS) == "cancelled"
    client = FakeClient.instances[0]
    assert client.posted == []  # neither a failure nor a partial result
    assert beats_stay_put(client)


def test_a_shutdown_interrupts_the_job_and_posts_nothing() -> None:
    after(0.2, request_shutdown)
    assert run_job(1, until_stopped, SETTINGS) == "interrupted"
    client = FakeClient.instances[0]
    assert client.posted == [] and beats_stay_put(client)
    assert run_job(2, until_stopped, SETTINGS) == "interrupted"  # and claims nothing new
    assert len(FakeClient.instances) == 1


def test_a_child_run_inline_stops_with_its_parent() -> None:
    outcomes: list[str] = []

    def parent(run: JobRun) -> dict[str, Any]:
        outcomes.append(run_job(2, until_stopped, SETTINGS, parent=run))
        run.check()
        return {}

    after(0.2, lambda: setattr(FakeClient.instances[0], "cancel", True))  # the parent's
    assert run_job(1, parent, SETTINGS) == "cancelled"
    assert outcomes == ["cancelled"]
    assert all(client.posted == [] for client in FakeClient.instances)
