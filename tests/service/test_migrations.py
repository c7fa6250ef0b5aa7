"""The schema comes only from Alembic: models and revisions agree, and revisions go both ways."""

from __future__ import annotations

from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect, select
from sqlalchemy.orm import Session

import service.db.models  # noqa: F401  (every table on the metadata)
from service.db.base import Base
from service.db.engine import make_engine
from service.db.migrate import current_revision, downgrade, head_revision, upgrade
from service.db.models import Job, Task
from tests.service.databases import drop_postgres_database, new_postgres_database


@pytest.fixture(params=["sqlite", "postgresql"])
def empty_database(request: pytest.FixtureRequest, tmp_path: Path):
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'migrations.sqlite'}"
        return
    url = new_postgres_database("simknot_migrations")
    yield url
    drop_postgres_database(url)


def _differences(url: str) -> list:
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            return list(compare_metadata(context, Base.metadata))
    finally:
        engine.dispose()


def _tables(url: str) -> set[str]:
    engine = make_engine(url)
    try:
        return set(inspect(engine).get_table_names()) - {"alembic_version"}
    finally:
        engine.dispose()


def test_models_and_migrations_agree(empty_database: str) -> None:
    upgrade(empty_database)
    assert current_revision(empty_database) == head_revision()
    assert _differences(empty_database) == []


def test_upgrade_downgrade_upgrade(empty_database: str) -> None:
    upgrade(empty_database)
    assert _tables(empty_database) == set(Base.metadata.tables)
    downgrade(empty_database, "base")
    assert _tables(empty_database) == set()
    assert current_revision(empty_database) is None
    upgrade(empty_database)
    assert _tables(empty_database) == set(Base.metadata.tables)
    assert _differences(empty_database) == []


def _task_and_job(url: str) -> tuple[tuple[int, str], int | None]:
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            task = connection.execute(select(Task.id, Task.name)).one()
            job_task = connection.execute(select(Job.task_id)).scalar_one()
            return (task.id, task.name), job_task
    finally:
        engine.dispose()


def test_task_discretize_revision_keeps_rows_both_ways(empty_database: str) -> None:
    """0002 adds ``tasks.discretize``; taking it back keeps the tasks and what points at them."""
    upgrade(empty_database)
    engine = make_engine(empty_database)
    try:
        with Session(engine) as session, session.begin():
            task = Task(name="mc", env_id="MountainCar-v0", env_kwargs={}, discretize="seed")
            session.add(task)
            session.flush()
            session.add(Job(kind="probe", queue="probe", task_id=task.id))
    finally:
        engine.dispose()

    downgrade(empty_database, "0001")
    assert current_revision(empty_database) == "0001"
    assert "discretize" not in {c["name"] for c in _columns(empty_database, "tasks")}
    assert _task_and_job(empty_database) == ((1, "mc"), 1)

    upgrade(empty_database)
    assert _task_and_job(empty_database) == ((1, "mc"), 1)
    engine = make_engine(empty_database)
    try:
        with Session(engine) as session:
            assert session.scalars(select(Task.discretize)).one() is None
    finally:
        engine.dispose()
    assert _differences(empty_database) == []


def _columns(url: str, table: str) -> list:
    engine = make_engine(url)
    try:
        return list(inspect(engine).get_columns(table))
    finally:
        engine.dispose()


def _add_task_with_job(url: str, name: str) -> int:
    engine = make_engine(url)
    try:
        with Session(engine) as session, session.begin():
            task = Task(name=name, env_id="CartPole-v1", env_kwargs={})
            session.add(task)
            session.flush()
            session.add(Job(kind="probe", queue="probe", task_id=task.id))
            return task.id
    finally:
        engine.dispose()


def _delete_task(url: str, task_id: int) -> None:
    engine = make_engine(url)
    try:
        with Session(engine) as session, session.begin():
            session.delete(session.get(Task, task_id))
    finally:
        engine.dispose()


def test_ids_are_never_reused_and_0004_keeps_rows(empty_database: str) -> None:
    """0004 copies every SQLite table to add AUTOINCREMENT; rows and their links survive."""
    upgrade(empty_database, "0003")
    first = _add_task_with_job(empty_database, "before")
    upgrade(empty_database)
    assert _task_and_job(empty_database) == ((first, "before"), first)

    _delete_task(empty_database, first)  # the job's task_id becomes null (ON DELETE SET NULL)
    second = _add_task_with_job(empty_database, "after")
    assert second > first  # the newest id was deleted; SQLite without AUTOINCREMENT reused it

    downgrade(empty_database, "0003")
    upgrade(empty_database)
    engine = make_engine(empty_database)
    try:
        with engine.connect() as connection:
            assert connection.execute(select(Task.id, Task.name)).all() == [(second, "after")]
            assert sorted(connection.execute(select(Job.task_id)).scalars(), key=str) == sorted(
                [None, second], key=str
            )
    finally:
        engine.dispose()
    assert _differences(empty_database) == []
