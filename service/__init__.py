"""SimKnoT's REST service (FastAPI + SQLAlchemy + Alembic).

The service owns the database and never imports torch, MuJoCo or ``workers``; it enqueues
Celery tasks by name. Its resources are built in a later issue.
"""
