"""Bearer tokens: random secrets, stored as SHA-256 hashes, with a ``user`` or ``worker`` role.

Users read everything and create, cancel and delete; workers read everything and post results
through ``/api/v1/worker``; neither can do the other's writes. On first start the service
creates one token of each role and writes it to ``<data-dir>/api-token`` and
``<data-dir>/worker-token`` (mode 0600), or adopts the secrets given in ``SIMKNOT_API_TOKEN`` /
``SIMKNOT_WORKER_TOKEN`` (e.g. a cluster's shared secrets) or already in those files.

An adopted secret must be at least ``MIN_SECRET_LENGTH`` (16) printable ASCII characters with
no spaces (surrounding whitespace, such as a file's final newline, is ignored): an empty or
short one is refused with a :class:`TokenError` at start, never silently replaced.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
import secrets
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from sqlalchemy import select

from service.datadir import private_dir, tighten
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
MIN_SECRET_LENGTH = 16
MAX_SECRET_LENGTH = 1024
_SECRET = re.compile(r"[\x21-\x7e]+")  # what a bearer token can carry: visible ASCII


class TokenError(ValueError):
    """A given secret the service refuses to adopt (empty, too short, or unprintable)."""


def check_secret(secret: str, source: str) -> str:
    """``secret`` without surrounding whitespace, if it can be a bearer token.

    Args:
        secret: The secret as given (a file's text, an environment variable).
        source: Where it came from, for the error (``/data/api-token``, ``SIMKNOT_API_TOKEN``).

    Raises:
        TokenError: empty or whitespace only, shorter than ``MIN_SECRET_LENGTH``, longer
            than ``MAX_SECRET_LENGTH``, or with characters other than visible ASCII.
    """
    stripped = secret.strip()
    fix = (
        f"give a token of {MIN_SECRET_LENGTH} or more visible ASCII characters, or remove it "
        "to have one generated"
    )
    if not stripped:
        raise TokenError(f"{source} is empty; {fix}")
    if len(stripped) < MIN_SECRET_LENGTH:
        raise TokenError(f"{source} holds a token of only {len(stripped)} characters; {fix}")
    if len(stripped) > MAX_SECRET_LENGTH:
        raise TokenError(f"{source} holds a token over {MAX_SECRET_LENGTH} characters; {fix}")
    if not _SECRET.fullmatch(stripped):
        raise TokenError(f"{source} holds a token with spaces or non-ASCII characters; {fix}")
    return stripped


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
        """Store a token (a new random one unless ``secret`` is given); the secret.

        Raises:
            TokenError: ``secret`` is given but cannot be a token (see ``check_secret``).
            ValueError: ``secret`` is already a token of the other role.
        """
        secret = new_secret() if secret is None else check_secret(secret, f"the secret of {name!r}")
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
    private_dir(path.parent)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as handle:
        handle.write(secret + "\n")


def _given_secret(path: Path, env_var: str) -> tuple[str, str] | None:
    """The secret given for a role and where it came from; ``None`` if none is given.

    An empty environment variable counts as unset; an existing file counts, even empty.
    """
    from_env = os.environ.get(env_var)
    if from_env:
        return check_secret(from_env, env_var), env_var
    if path.exists():
        secret = check_secret(path.read_text(errors="replace"), str(path))
        tighten(path)  # an operator's file may have been readable by all
        return secret, str(path)
    return None


def bootstrap_tokens(tokens: TokenStore, data_dir: Path) -> dict[Role, Path | None]:
    """Make sure a user and a worker token exist, as the module docstring says.

    Returns:
        Where each role's secret can be read (``None`` when it came from the environment).

    Raises:
        TokenError: a given secret is empty, too short or unprintable (nothing is stored).
    """
    given = {
        role: _given_secret(data_dir / filename, env_var)
        for role, (filename, env_var) in TOKEN_FILES.items()
    }  # every secret is checked before any is stored
    where: dict[Role, Path | None] = {}
    for role, (filename, env_var) in TOKEN_FILES.items():
        path = data_dir / filename
        found = given[role]
        if found is not None:
            secret, source = found
            from_env = source == env_var
            tokens.create(f"{role} ({env_var if from_env else path.name})", role, secret)
            where[role] = None if from_env else path
        else:
            secret = new_secret()
            tokens.create(f"{role} ({path.name})", role, secret)
            _write_secret(path, secret)
            where[role] = path
    return where
