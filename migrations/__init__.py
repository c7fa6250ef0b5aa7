"""Alembic revisions of the service's schema (the only way the schema changes)."""
