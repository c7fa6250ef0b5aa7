"""The schema comes only from Alembic: models and revisions agree, and revisions go both ways."""

from __future__ import annotations

from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

import service.db.models  # noqa: F401  (every table on the metadata)
from service.db.base import Base
from service.db.engine import make_engine
from service.db.migrate import current_revision, downgrade, head_revision, upgrade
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
