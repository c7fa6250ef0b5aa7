"""SIGTERM to a pool process that runs a job stops the job instead of the process."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from workers import celery_app
from workers.jobs import runner


def test_sigterm_during_a_job_requests_a_shutdown_and_the_handler_is_restored(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(runner, "_shutdown", threading.Event())
    seen: list[int] = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        with celery_app._sigterm_stops_the_job():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # the handler runs in this (main) thread
            assert runner.shutting_down()
        assert seen == []  # the job's handler took it, not the process's
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        assert seen == [signal.SIGTERM]  # the process's handler is back
    finally:
        signal.signal(signal.SIGTERM, previous)
