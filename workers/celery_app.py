"""The Celery app: one thin task per job kind, registered under the service's task names.

Each task takes a job id, and the job's spec comes from the service; results go back over
HTTP. Configuration: ``acks_late`` with ``task_reject_on_worker_lost`` (a job whose worker
dies is delivered again), prefetch 1, soft/hard time limits, a visibility timeout longer
than the hard limit, and one queue per kind family so long jobs can get workers of their own.

A pool process that gets SIGTERM while it runs a job stops the job at its next stop check
(``workers.jobs.runner.request_shutdown``: within about a second), reporting nothing, instead
of dying inside it; an idle one exits at once, as Celery's children always did. ``simknot
serve`` sends SIGTERM to the whole worker (main and pool processes) when it stops, so its
worker leaves within seconds and the service's reaper re-queues the job it was running.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any

from celery import Celery
from celery.exceptions import Reject, SoftTimeLimitExceeded

from contract.jobs import QUEUES as KIND_QUEUES
from contract.jobs import TASK_NAMES
from workers.broker import broker_options
from workers.core.envs.registry import import_env_modules_from_environ
from workers.jobs.runner import Handler, request_shutdown, run_job, running_jobs, shutting_down
from workers.settings import WorkerSettings

log = logging.getLogger(__name__)


def handlers() -> dict[str, Handler]:
    """Job kind → the function that does it (imported on first use: they pull in torch)."""
    from workers.jobs.align import align_job
    from workers.jobs.probe import probe_job
    from workers.jobs.sequence import sequence_job
    from workers.jobs.train import train_job
    from workers.jobs.transfer import transfer_job
    from workers.jobs.transfer_matrix import transfer_matrix_job

    return {
        "probe": probe_job,
        "train": train_job,
        "align": align_job,
        "transfer": transfer_job,
        "sequence": sequence_job,
        "transfer-matrix": transfer_matrix_job,
    }


def create_celery(settings: WorkerSettings | None = None) -> Celery:
    """The worker's Celery app, configured from ``settings`` (``SIMKNOT_*`` by default)."""
    settings = settings or WorkerSettings()
    hard = settings.job_hard_limit_seconds
    app = Celery("simknot", set_as_current=False)
    app.conf.update(
        **broker_options(settings.resolved_broker_url()),
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        task_time_limit=hard,
        task_soft_time_limit=hard - 60,
        broker_transport_options={"visibility_timeout": hard + 3600}
        if not settings.resolved_broker_url().startswith("sqla+")
        else {},
        broker_connection_retry_on_startup=True,
        task_serializer="json",
        accept_content=["json"],
        task_create_missing_queues=True,
        task_default_queue="train",
        worker_hijack_root_logger=False,
        worker_send_task_events=False,
        result_backend=None,
        task_ignore_result=True,
        task_routes={TASK_NAMES[kind]: {"queue": queue} for kind, queue in KIND_QUEUES.items()},
    )
    for kind in KIND_QUEUES:
        _register(app, kind, settings)
    return app


def _register(app: Celery, kind: str, settings: WorkerSettings) -> None:
    def task(job_id: int) -> str:
        import torch

        torch.set_num_threads(1)  # small nets are overhead-bound: one thread per process
        if shutting_down():  # this process stopped a job on SIGTERM: it takes no other
            raise Reject("the worker process is stopping", requeue=True)
        try:
            with _sigterm_stops_the_job():
                outcome = run_job(job_id, handlers()[kind], settings)
        except SoftTimeLimitExceeded:
            log.error("job %s hit the soft time limit", job_id)
            raise
        log.info("job %s (%s): %s", job_id, kind, outcome)
        return outcome

    task.__name__ = f"run_{kind.replace('-', '_')}"
    app.task(name=f"simknot.{kind}")(task)


def _stop_job_on_sigterm(signum: int, frame: FrameType | None) -> None:
    """SIGTERM while a job runs: stop it cooperatively (see the module docstring)."""
    log.warning("SIGTERM: stopping job(s) %s; the service will re-queue them", running_jobs())
    request_shutdown()


@contextlib.contextmanager
def _sigterm_stops_the_job() -> Iterator[None]:
    """While a job runs here, SIGTERM stops it instead of ending the process.

    Installed per job, not once: billiard sets its own SIGTERM handler (``sys.exit``) in
    each pool process after Celery's initialiser, and that one stays for idle processes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield  # signals reach the main thread only (a thread pool): nothing to install
        return
    previous = signal.signal(signal.SIGTERM, _stop_job_on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None, settings: WorkerSettings | None = None) -> Any:
    """Run a worker (``simknot worker`` calls this)."""
    import_env_modules_from_environ(os.environ)  # plain ids the operator's modules register
    app = create_celery(settings)
    return app.worker_main(argv or ["worker"])
