"""Token bodies."""

from __future__ import annotations

from pydantic import BaseModel

from service.auth import Role


class Me(BaseModel):
    """The caller's token: its name and role (never its secret)."""

    name: str
    role: Role
    """``user`` tokens read and submit; ``worker`` tokens post job state and results."""
