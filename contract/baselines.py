"""Scratch baselines shared across sequences: their key, and the bodies that carry them.

A scratch baseline (SAC from scratch on a step's task and seeds, Eq. 6.1's denominator) is a
pure function of its inputs: the task spec, the seeds, the part of the budget SAC reads, the
SAC settings, the core's code version and the versions of the libraries that compute a curve
(``workers.core.lifelong.baseline.baseline_inputs`` builds them). Its key is the SHA-256 of
those inputs' canonical JSON, computed the same way by the workers and the service (which
refuses a body whose key is not its inputs').
"""

from __future__ import annotations

import hashlib
import json
import math
from datetime import datetime
from typing import Annotated, Any

from pydantic import Field, model_validator

from contract.common import MAX_STEPS, FiniteFloat, Input, JsonObject, Output

BaselineKey = Annotated[str, Field(pattern=r"^[0-9a-f]{64}$", examples=["ab12" + "0" * 60])]
MAX_BASELINE_POINTS = 100_000
"""Evaluation points of one stored baseline, at most."""
MAX_BASELINE_SEEDS = 64


def baseline_key(inputs: dict[str, Any]) -> str:
    """The key of a baseline's inputs: the SHA-256 of their canonical JSON."""
    canonical = json.dumps(inputs, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode()).hexdigest()


class BaselineCreate(Input):
    """A trained scratch baseline, kept for reuse (``PUT /worker/baselines/{key}``)."""

    inputs: JsonObject
    """What it was computed from; the key must be :func:`baseline_key` of it."""
    steps: list[Annotated[int, Field(ge=0, le=MAX_STEPS, strict=True)]] = Field(
        max_length=MAX_BASELINE_POINTS
    )
    """Evaluation points (env steps), strictly increasing."""
    curves: list[list[FiniteFloat]] = Field(min_length=1, max_length=MAX_BASELINE_SEEDS)
    """Mean evaluation return per seed (one row per seed, one value per step)."""
    origin: JsonObject = Field(default_factory=dict)
    """Where it was trained (sequence, step, job, the service runs that hold its curves)."""

    @model_validator(mode="after")
    def _shape(self) -> BaselineCreate:
        if any(b <= a for a, b in zip(self.steps, self.steps[1:], strict=False)):
            raise ValueError("steps must be strictly increasing")
        if any(len(row) != len(self.steps) for row in self.curves):
            raise ValueError("every row of curves needs one value per step")
        if any(not math.isfinite(v) for row in self.curves for v in row):  # belt and braces
            raise ValueError("curves must be finite")
        return self


class BaselineOut(Output):
    """A stored scratch baseline."""

    key: str
    env_id: str
    """The task's environment (from ``inputs``), for people scanning a list."""
    seeds: list[int]
    inputs: dict[str, Any]
    steps: list[int]
    curves: list[list[float]]
    origin: dict[str, Any]
    created_at: datetime
