"""The schema comes only from Alembic: models and revisions agree, and revisions go both ways."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import Integer, String, inspect, select
from sqlalchemy import column as sa_column
from sqlalchemy import table as sa_table
from sqlalchemy.orm import Session

import service.db.models  # noqa: F401  (every table on the metadata)
from contract.similarity import CellDetails
from service.db.base import Base, JSONType
from service.db.engine import make_engine
from service.db.migrate import current_revision, downgrade, head_revision, upgrade
from service.db.models import (
    Job,
    JobEvent,
    KnowledgeBase,
    KnowledgeBaseEntry,
    ScratchBaseline,
    Sequence,
    SimilarityCell,
    SimilarityMatrix,
    SimilarityRow,
    Task,
)
from service.store.similarity import RowScores, sequence_rows
from tests.support.databases import drop_postgres_database, new_postgres_database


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


# ---- 0005: a step's similarity lives only in its matrix row ----------------------------------

STEPS_AT_0004 = sa_table(
    "sequence_steps",
    sa_column("sequence_id", Integer),
    sa_column("position", Integer),
    sa_column("task_id", Integer),
    sa_column("status", String),
    sa_column("metrics", JSONType),
    sa_column("similarity", JSONType),
    sa_column("similarity_details", JSONType),
)
"""``sequence_steps`` before 0005 (the models no longer have its similarity columns)."""

DETAILS = {
    "seeds": 2,
    "score_std": 0.02,
    "reference_scores": {"collapse": 0.7},
    "margin": 0.1,
    "diagnostics": None,
    "collapsed": False,
}
OTHER_DETAILS = {**DETAILS, "margin": -0.2}


def _sequence_at_0004(url: str) -> tuple[int, int, int]:
    """A three-step sequence whose step JSON and cells disagree as they could before 0005.

    Step 0 scores entries 1 and 2 and a deleted one (987654) but only entry 1 has a cell;
    step 1 scores nothing (details null, as rows before 0003); step 2 scores entry 2 and its
    matrix row is missing. Returns the sequence id and the two entry ids.
    """
    engine = make_engine(url)
    try:
        with Session(engine) as session, session.begin():
            task = Task(name="ip", env_id="InvertedPendulum-v5", env_kwargs={})
            kb = KnowledgeBase(name="kb")
            session.add_all([task, kb])
            session.flush()
            first, second = (
                KnowledgeBaseEntry(
                    knowledge_base_id=kb.id, task_id=task.id, kind="continuous", n_transitions=1
                )
                for _ in range(2)
            )
            sequence = Sequence(
                name="s", knowledge_base_id=kb.id, method="simknot", budget="smoke", seeds=[0]
            )
            session.add_all([first, second, sequence])
            session.flush()
            matrix = SimilarityMatrix(name="sequence matrix", sequence_id=sequence.id)
            session.add(matrix)
            session.flush()
            rows = [
                SimilarityRow(matrix_id=matrix.id, index=i, label=f"{i}: ip", task_id=task.id)
                for i in (0, 1)
            ]
            session.add_all(rows)
            session.flush()
            session.add(
                SimilarityCell(row_id=rows[0].id, entry_id=first.id, value=0.5, details=DETAILS)
            )
            e1, e2 = str(first.id), str(second.id)
            step_json = [
                (
                    {e1: 0.5, e2: 0.25, "987654": 0.1},
                    {e2: OTHER_DETAILS, "987654": DETAILS},
                ),
                ({}, None),
                ({e2: 0.75}, {}),
            ]
            session.execute(
                STEPS_AT_0004.insert(),
                [
                    {
                        "sequence_id": sequence.id,
                        "position": position,
                        "task_id": task.id,
                        "status": "succeeded",
                        "metrics": {},
                        "similarity": similarity,
                        "similarity_details": details,
                    }
                    for position, (similarity, details) in enumerate(step_json)
                ],
            )
            return sequence.id, first.id, second.id
    finally:
        engine.dispose()


def _rows_from_cells(url: str, sequence_id: int) -> dict[int, RowScores]:
    engine = make_engine(url)
    try:
        with Session(engine) as session:
            return sequence_rows(session, sequence_id)
    finally:
        engine.dispose()


def _step_json(url: str) -> list[tuple[Any, Any]]:
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            statement = select(
                STEPS_AT_0004.c.similarity, STEPS_AT_0004.c.similarity_details
            ).order_by(STEPS_AT_0004.c.position)
            return [tuple(row) for row in connection.execute(statement)]
    finally:
        engine.dispose()


def test_0005_moves_step_similarity_into_the_cells_and_back(empty_database: str) -> None:
    """The upgrade keeps every score of an existing entry (as a cell) and drops the rest;
    the downgrade rebuilds the step columns from the cells."""
    upgrade(empty_database, "0004")
    sequence_id, first, second = _sequence_at_0004(empty_database)
    e1, e2 = str(first), str(second)
    cell_details = {e1: CellDetails(**DETAILS), e2: CellDetails(**OTHER_DETAILS)}
    expected = {
        0: RowScores(scores={e1: 0.5, e2: 0.25}, details=cell_details),
        2: RowScores(scores={e2: 0.75}),
    }

    upgrade(empty_database)
    step_columns = {c["name"] for c in _columns(empty_database, "sequence_steps")}
    assert {"similarity", "similarity_details"}.isdisjoint(step_columns)
    assert _rows_from_cells(empty_database, sequence_id) == expected
    assert _differences(empty_database) == []

    downgrade(empty_database, "0004")
    assert _step_json(empty_database) == [
        ({e1: 0.5, e2: 0.25}, {e1: DETAILS, e2: OTHER_DETAILS}),
        ({}, {}),
        ({e2: 0.75}, {}),
    ]
    nullable = {c["name"]: c["nullable"] for c in _columns(empty_database, "sequence_steps")}
    assert (nullable["similarity"], nullable["similarity_details"]) == (False, True)

    upgrade(empty_database)
    assert _rows_from_cells(empty_database, sequence_id) == expected
    assert _differences(empty_database) == []


# ---- 0006: job events -------------------------------------------------------------------------


def _event_rows(url: str) -> list[tuple[int, int, str, Any]]:
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            statement = select(JobEvent.id, JobEvent.job_id, JobEvent.event, JobEvent.detail)
            return [tuple(row) for row in connection.execute(statement.order_by(JobEvent.id))]
    finally:
        engine.dispose()


def _add_events(url: str, job_id: int, *events: str) -> None:
    engine = make_engine(url)
    try:
        with Session(engine) as session, session.begin():
            session.add_all(JobEvent(job_id=job_id, event=event) for event in events)
    finally:
        engine.dispose()


def test_0006_adds_job_events_that_go_with_their_job(empty_database: str) -> None:
    """A job from before 0006 keeps its row and has no history; deleting a job deletes its
    events (``ON DELETE CASCADE``) and their ids are not handed out again; the downgrade drops
    only the events."""
    upgrade(empty_database, "0005")
    task_id = _add_task_with_job(empty_database, "before")
    upgrade(empty_database)
    assert _event_rows(empty_database) == []

    _add_events(empty_database, 1, "queued", "started")
    doomed = _add_task_with_job(empty_database, "doomed")  # job 2
    _add_events(empty_database, 2, "queued")
    engine = make_engine(empty_database)
    try:
        with Session(engine) as session, session.begin():
            session.delete(session.get(Job, 2))
    finally:
        engine.dispose()
    _add_events(empty_database, 1, "succeeded")
    assert _event_rows(empty_database) == [
        (1, 1, "queued", {}),
        (2, 1, "started", {}),
        (4, 1, "succeeded", {}),  # the deleted job's event had id 3
    ]

    downgrade(empty_database, "0005")
    assert "job_events" not in _tables(empty_database)
    _delete_task(empty_database, doomed)
    assert _task_and_job(empty_database) == ((task_id, "before"), task_id)
    upgrade(empty_database)
    assert _event_rows(empty_database) == []
    assert _differences(empty_database) == []


# ---- 0007: scratch baselines ------------------------------------------------------------------


def test_0007_adds_scratch_baselines_and_its_downgrade_drops_only_them(
    empty_database: str,
) -> None:
    """The table comes and goes alone; the schema then matches the models again."""
    upgrade(empty_database, "0006")
    task_id = _add_task_with_job(empty_database, "before")
    assert "scratch_baselines" not in _tables(empty_database)
    upgrade(empty_database)
    assert "scratch_baselines" in _tables(empty_database)
    engine = make_engine(empty_database)
    try:
        with Session(engine) as session, session.begin():
            session.add(ScratchBaseline(key="a" * 64, env_id="X-v0", seeds=[0], inputs={},
                                        steps=[0], curves=[[1.0]], origin={}))  # fmt: skip
    finally:
        engine.dispose()
    downgrade(empty_database, "0006")
    assert "scratch_baselines" not in _tables(empty_database)
    assert _task_and_job(empty_database) == ((task_id, "before"), task_id)
    upgrade(empty_database)
    assert _differences(empty_database) == []
