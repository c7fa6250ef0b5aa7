"""Persistence: ORM models, engines and Alembic migrations."""
