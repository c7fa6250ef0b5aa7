"""Task bodies."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import Field

from service.schemas.common import FiniteFloat, Input, JsonObject, Name, Output

Reward = Literal["default", "dense", "sparse"]


class TaskCreate(Input):
    """A task to register: any Gymnasium env id (``module:Id`` for third-party ones)."""

    name: Name
    env_id: str = Field(min_length=1, max_length=300, examples=["InvertedPendulum-v5"])
    env_kwargs: JsonObject = Field(default_factory=dict)
    reward: Reward = "default"
    threshold: FiniteFloat | None = None


class TaskOut(Output):
    """A registered task.

    ``status`` is ``probing`` until a worker has read its spaces, then ``ready`` (with
    ``spaces`` and ``kind``: ``continuous``, ``discrete`` or ``hybrid``) or ``invalid`` (with
    ``error``).
    """

    id: int
    name: str
    env_id: str
    env_kwargs: dict[str, Any]
    reward: str
    threshold: float | None
    status: str
    kind: str | None
    spaces: dict[str, Any] | None
    error: str | None
    probe_job_id: int | None = None
    created_at: datetime
