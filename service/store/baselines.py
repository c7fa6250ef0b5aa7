"""Scratch baselines kept for reuse: workers store them, steps reuse them, users list them."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from contract.baselines import BaselineCreate, BaselineOut, baseline_key
from contract.common import Page
from service.db.models import ScratchBaseline
from service.errors import InvalidInput, NotFound
from service.store.context import StoreContext
from service.store.pagination import paginate


def _env_id(body: BaselineCreate) -> str:
    task = body.inputs.get("task")
    env_id = task.get("env_id") if isinstance(task, dict) else None
    if not isinstance(env_id, str) or not env_id or len(env_id) > 200:
        raise InvalidInput("inputs.task.env_id", "a baseline's inputs name its task's env_id")
    return env_id


def _seeds(body: BaselineCreate) -> list[int]:
    seeds = body.inputs.get("seeds")
    if not isinstance(seeds, list) or not all(type(s) is int for s in seeds):
        raise InvalidInput("inputs.seeds", "a baseline's inputs list its seeds")
    if len(seeds) != len(body.curves):
        raise InvalidInput("curves", f"one row per seed: {len(seeds)} seeds in inputs")
    return list(seeds)


class BaselineStore:
    """Scratch baselines by key."""

    def __init__(self, ctx: StoreContext) -> None:
        self.ctx = ctx

    def put(self, key: str, body: BaselineCreate) -> tuple[BaselineOut, bool]:
        """Keep a baseline under ``key``; ``True`` with it if one was stored there already.

        The first baseline of a key stays: they are equal by construction.
        """
        if baseline_key(body.inputs) != key:
            raise InvalidInput("key", "not the SHA-256 of the inputs' canonical JSON")
        env_id, seeds = _env_id(body), _seeds(body)
        try:
            with self.ctx.writing() as session:
                stored = self._find(session, key)
                if stored is not None:
                    return BaselineOut.model_validate(stored), True
                row = ScratchBaseline(
                    key=key, env_id=env_id, seeds=seeds, inputs=body.inputs, steps=body.steps,
                    curves=body.curves, origin=body.origin,
                )  # fmt: skip
                session.add(row)
                session.flush()
                return BaselineOut.model_validate(row), False
        except IntegrityError:  # another worker stored the same key in between
            return self.get(key), True

    def get(self, key: str) -> BaselineOut:
        """The baseline stored under ``key``."""
        with self.ctx.reading() as session:
            row = self._find(session, key)
            if row is None:
                raise NotFound("baseline", key)
            return BaselineOut.model_validate(row)

    def page(self, limit: int, cursor: str | None, env_id: str | None) -> Page[BaselineOut]:
        """Baselines in the order they were stored (``env_id``: of that environment only)."""
        statement = select(ScratchBaseline)
        if env_id is not None:
            statement = statement.where(ScratchBaseline.env_id == env_id)
        with self.ctx.reading() as session:
            rows, next_cursor = paginate(session, statement, ScratchBaseline.id, limit, cursor)
            items = [BaselineOut.model_validate(row) for row in rows]
            return Page(items=items, next_cursor=next_cursor)

    def delete(self, key: str) -> None:
        """Forget a baseline: the next step with its key trains it again."""
        with self.ctx.writing() as session:
            row = self._find(session, key)
            if row is None:
                raise NotFound("baseline", key)
            session.delete(row)

    @staticmethod
    def _find(session: Session, key: str) -> ScratchBaseline | None:
        return session.scalar(select(ScratchBaseline).where(ScratchBaseline.key == key))
