"""The Celery app registers what the service enqueues, with the settings redelivery needs."""

from __future__ import annotations

from pathlib import Path

from contract.jobs import QUEUE_NAMES, TASK_NAMES
from contract.jobs import QUEUES as KIND_QUEUES
from workers.broker import FastPollingSQLTransport, broker_options
from workers.celery_app import create_celery
from workers.settings import WorkerSettings


def test_every_service_task_name_is_registered_on_its_queue(tmp_path: Path) -> None:
    app = create_celery(WorkerSettings(data_dir=tmp_path))
    registered = {name for name in app.tasks if name.startswith("simknot.")}
    assert registered == set(TASK_NAMES.values())
    assert set(QUEUE_NAMES) == set(KIND_QUEUES.values())
    for kind, name in TASK_NAMES.items():
        assert app.conf.task_routes[name] == {"queue": KIND_QUEUES[kind]}


def test_redelivery_settings(tmp_path: Path) -> None:
    conf = create_celery(WorkerSettings(data_dir=tmp_path, job_hard_limit_seconds=600)).conf
    assert conf.task_acks_late and conf.task_reject_on_worker_lost
    assert conf.worker_prefetch_multiplier == 1
    assert (conf.task_time_limit, conf.task_soft_time_limit) == (600, 540)


def test_the_embedded_broker_polls_fast_and_redis_gets_a_long_visibility(tmp_path: Path) -> None:
    sqlite = broker_options(f"sqla+sqlite:///{tmp_path}/broker.sqlite")
    assert sqlite["broker_transport"] is FastPollingSQLTransport
    assert sqlite["broker_url"] == f"sqlite:///{tmp_path}/broker.sqlite"
    assert FastPollingSQLTransport.polling_interval <= 0.1
    app = create_celery(WorkerSettings(data_dir=tmp_path))
    assert app.conf.broker_transport_options == {}  # kombu would pass them to create_engine
    redis = create_celery(
        WorkerSettings(
            data_dir=tmp_path, broker_url="redis://127.0.0.1:6379/0", job_hard_limit_seconds=600
        )
    )
    assert redis.conf.broker_transport_options["visibility_timeout"] > 600
