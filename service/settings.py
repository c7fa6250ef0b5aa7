"""The service's settings, read from ``SIMKNOT_*`` environment variables (pydantic-settings).

Everything has an embedded default under ``data_dir``: a SQLite database, a SQLite Celery
broker (kombu's SQLAlchemy transport) and artifacts on the local disk. PostgreSQL, Redis and an
S3-compatible store are the same code with other URLs.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

MIB = 1024 * 1024


class Settings(BaseSettings):
    """Configuration of one service process. Each field is ``SIMKNOT_<NAME>`` in the env."""

    model_config = SettingsConfigDict(env_prefix="SIMKNOT_", extra="ignore")

    data_dir: Path = Path("data")
    """Where the embedded defaults live: database, broker, artifacts and token files."""
    database_url: str | None = None
    """SQLAlchemy URL; ``None`` means ``sqlite:///<data_dir>/simknot.sqlite``."""
    broker_url: str | None = None
    """Celery broker URL; ``None`` means ``sqla+sqlite:///<data_dir>/broker.sqlite``."""
    handler_threads: int = Field(default=8, ge=1)
    """Threads that run request handlers (each holds one database connection at a time)."""
    database_pool_size: int = Field(default=10, ge=1)
    """Database connections each API process keeps open (PostgreSQL: mind max_connections)."""
    artifact_url: str | None = None
    """Artifact store: a folder path or ``file://`` URL, or ``s3://bucket/prefix``; ``None``
    means ``<data_dir>/artifacts``."""
    s3_endpoint_url: str | None = None
    """Endpoint of an S3-compatible store (MinIO, Ceph...); ``None`` means AWS."""
    auth_enabled: bool = True
    """Bearer tokens on every ``/api/v1`` route. Off only for throwaway local experiments."""
    token_cache_seconds: float = Field(default=10.0, ge=0)
    """How long a verified token is trusted without asking the database (revocation delay)."""
    max_body_bytes: int = Field(default=16 * MIB, ge=1024)
    """Largest JSON request body; bigger ones get 413."""
    max_artifact_bytes: int = Field(default=4096 * MIB, ge=1024)
    """Largest artifact upload through ``PUT /api/v1/worker/artifacts/{id}/content``."""
    max_metric_points: int = Field(default=100_000, ge=1000)
    """Most metric points in one worker batch (at least 1,000 by contract)."""
    heartbeat_timeout_seconds: float = Field(default=120.0, gt=0)
    """A running job with no heartbeat for this long is taken from its worker by the reaper."""
    env_modules: str = ""
    """Comma-separated modules trusted in ``module:EnvId-v0`` task ids (e.g. ``my_envs``); a
    worker imports them to register the env. Empty: registered Gymnasium ids only."""
    max_attempts: int = Field(default=3, ge=1)
    """Deliveries of a job before the reaper marks it failed instead of re-queueing it."""
    redispatch_seconds: float = Field(default=600.0, gt=0)
    """A job still queued this long after it was sent is sent again (a broker can lose a
    message: a restart without persistence, a flushed queue). A duplicate is harmless: the
    second delivery to claim a job is refused."""
    reaper_interval_seconds: float = Field(default=15.0, gt=0)
    """How often the background loop reaps stale jobs and re-sends undispatched ones."""
    run_reaper: bool = True
    """Run the reaper loop inside this process (one per API process is harmless)."""
    bootstrap_tokens: bool = True
    """Create the user and worker tokens on start if none exist (see ``service.auth``)."""
    migrate_on_start: bool = True
    """Apply Alembic migrations (``upgrade head``) when the app starts (embedded default)."""

    def allowed_env_modules(self) -> frozenset[str]:
        """``env_modules`` as a set of module names."""
        return frozenset(name.strip() for name in self.env_modules.split(",") if name.strip())

    def resolved_database_url(self) -> str:
        """The database URL, with the embedded SQLite default filled in."""
        return self.database_url or f"sqlite:///{(self.data_dir / 'simknot.sqlite').resolve()}"

    def resolved_broker_url(self) -> str:
        """The broker URL, with the embedded SQLite default filled in."""
        return self.broker_url or f"sqla+sqlite:///{(self.data_dir / 'broker.sqlite').resolve()}"

    def resolved_artifact_url(self) -> str:
        """The artifact store URL, with the embedded local default filled in."""
        return self.artifact_url or str((self.data_dir / "artifacts").resolve())
