"""Bearer tokens: random secrets, stored as SHA-256 hashes, with a ``user`` or ``worker`` role.

Users read everything and create, cancel and delete; workers read everything and post results
through ``/api/v1/worker``; neither can do the other's writes. On first start the service
creates one token of each role and writes it to ``<data-dir>/api-token`` and
``<data-dir>/worker-token`` (mode 0600), or adopts the secrets given in ``SIMKNOT_API_TOKEN`` /
``SIMKNOT_WORKER_TOKEN`` (e.g. a cluster's shared secrets).
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from sqlalchemy import select

from service.db.base import utcnow
from service.db.models import ApiToken
from service.errors import Unauthorized
from service.store.context import StoreContext

Role = Literal["user", "worker"]
TOKEN_PREFIX = "skt_"
TOKEN_FILES: dict[Role, tuple[str, str]] = {
    "user": ("api-token", "SIMKNOT_API_TOKEN"),
    "worker": ("worker-token", "SIMKNOT_WORKER_TOKEN"),
}


@dataclass(frozen=True)
class Principal:
    """Who is calling."""

    token_id: int
    name: str
    role: Role

    @property
    def idempotency_scope(self) -> str:
        """Keys of all workers share one scope (a redelivered job may land on another)."""
        return "worker" if self.role == "worker" else f"user:{self.token_id}"


def new_secret() -> str:
    """A fresh token: 32 random bytes, URL-safe."""
    return TOKEN_PREFIX + secrets.token_urlsafe(32)


def hash_secret(secret: str) -> str:
    """What the database keeps of a token (a fast hash suffices for 256-bit secrets)."""
    return hashlib.sha256(secret.encode()).hexdigest()


class TokenStore:
    """Token creation, lookup (with a short cache) and revocation."""

    def __init__(self, ctx: StoreContext) -> None:
        self.ctx = ctx
        self._cache: dict[str, tuple[Principal, float]] = {}
        self._lock = threading.Lock()

    def create(self, name: str, role: Role, secret: str | None = None) -> str:
        """Store a token (a new random one unless ``secret`` is given); the secret."""
        secret = secret or new_secret()
        with self.ctx.writing() as session:
            digest = hash_secret(secret)
            existing = session.scalar(select(ApiToken).where(ApiToken.token_hash == digest))
            if existing is None:
                session.add(ApiToken(name=name, role=role, token_hash=digest))
            elif existing.role != role:
                raise ValueError(f"that secret is already a {existing.role} token")
        return secret

    def describe(self) -> list[dict[str, object]]:
        """Every token's id, name, role and dates (never a secret: none is stored)."""
        with self.ctx.reading() as session:
            return [
                {
                    "id": token.id,
                    "name": token.name,
                    "role": token.role,
                    "created_at": token.created_at.isoformat(),
                    "revoked_at": token.revoked_at.isoformat() if token.revoked_at else None,
                }
                for token in session.scalars(select(ApiToken).order_by(ApiToken.id))
            ]

    def revoke_id(self, token_id: int) -> bool:
        """Revoke a token by id; ``False`` if there is none."""
        with self.ctx.writing() as session:
            token = session.get(ApiToken, token_id)
            if token is None:
                return False
            token.revoked_at = token.revoked_at or utcnow()
            digest = token.token_hash
        with self._lock:
            self._cache.pop(digest, None)
        return True

    def cached(self, secret: str) -> Principal | None:
        """The principal if the cache vouches for the secret now (no database access)."""
        with self._lock:
            entry = self._cache.get(hash_secret(secret))
        if entry is not None and entry[1] > time.monotonic():
            return entry[0]
        return None

    def authenticate(self, secret: str) -> Principal:
        """The principal behind a bearer secret.

        Raises:
            Unauthorized: unknown or revoked token.
        """
        digest = hash_secret(secret)
        now = time.monotonic()
        with self._lock:
            cached = self._cache.get(digest)
        if cached is not None and cached[1] > now:
            return cached[0]
        with self.ctx.reading() as session:
            token = session.scalar(select(ApiToken).where(ApiToken.token_hash == digest))
            if (
                token is None
                or token.revoked_at is not None
                or not hmac.compare_digest(token.token_hash, digest)
            ):
                raise Unauthorized("unknown or revoked token")
            role: Role = "worker" if token.role == "worker" else "user"
            principal = Principal(token_id=token.id, name=token.name, role=role)
        with self._lock:
            self._cache[digest] = (principal, now + self.ctx.settings.token_cache_seconds)
        return principal


def _write_secret(path: Path, secret: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as handle:
        handle.write(secret + "\n")


def bootstrap_tokens(tokens: TokenStore, data_dir: Path) -> dict[Role, Path | None]:
    """Make sure a user and a worker token exist, as the module docstring says.

    Returns:
        Where each role's secret can be read (``None`` when it came from the environment).
    """
    where: dict[Role, Path | None] = {}
    for role, (filename, env_var) in TOKEN_FILES.items():
        path = data_dir / filename
        from_env = os.environ.get(env_var)
        if from_env:
            tokens.create(f"{role} ({env_var})", role, from_env)
            where[role] = None
        elif path.exists():
            tokens.create(f"{role} ({path.name})", role, path.read_text().strip())
            where[role] = path
        else:
            secret = new_secret()
            tokens.create(f"{role} ({path.name})", role, secret)
            _write_secret(path, secret)
            where[role] = path
    return where
