"""Worker settings, from ``SIMKNOT_*`` environment variables (the same names as the service's).

A worker needs the service's URL and a worker token (``SIMKNOT_WORKER_TOKEN``, else
``<data-dir>/worker-token``) and the broker URL; it never touches the database.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class WorkerSettings(BaseSettings):
    """Configuration of one worker process. Each field is ``SIMKNOT_<NAME>`` in the env."""

    model_config = SettingsConfigDict(env_prefix="SIMKNOT_", extra="ignore")

    data_dir: Path = Path("data")
    """The embedded default's folder (broker file, token files); the cache lives below it."""
    api_url: str = "http://127.0.0.1:8000"
    """Where the service is."""
    worker_token: str | None = None
    """The worker's bearer token; ``None`` reads ``<data_dir>/worker-token``."""
    broker_url: str | None = None
    """Celery broker; ``None`` means ``sqla+sqlite:///<data_dir>/broker.sqlite``."""
    heartbeat_seconds: float = Field(default=5.0, gt=0)
    """How often a running job tells the service it is alive (and learns of a cancel)."""
    job_hard_limit_seconds: int = Field(default=12 * 3600, ge=60)
    """Celery's hard time limit per job; the soft limit (which fails the job cleanly) is a
    minute earlier. The broker's visibility timeout is longer than both."""
    fan_out: bool = True
    """Align a target with each entry in child ``align`` jobs that other workers can take
    (this one runs those nobody took); off: align them all here."""
    fan_out_grace_seconds: float = Field(default=2.0, ge=0)
    """How long idle workers get to take a step's child jobs before its parent runs them."""
    cache_dir: Path | None = None
    """Downloaded knowledge-base entries; ``None`` means ``<data_dir>/worker-cache``."""

    def resolved_broker_url(self) -> str:
        """The broker URL, with the embedded SQLite default filled in."""
        return self.broker_url or f"sqla+sqlite:///{(self.data_dir / 'broker.sqlite').resolve()}"

    def resolved_cache_dir(self) -> Path:
        """Where downloaded entries are kept."""
        return self.cache_dir or self.data_dir / "worker-cache"

    def token(self) -> str:
        """The worker token (from the environment or the token file)."""
        if self.worker_token:
            return self.worker_token
        path = self.data_dir / "worker-token"
        if not path.exists():
            raise RuntimeError(
                f"no worker token: set SIMKNOT_WORKER_TOKEN or start the API once with "
                f"--data-dir {self.data_dir} (it writes {path})"
            )
        return path.read_text().strip()
