"""A step's scratch baseline (Eq. 6.1's denominator): reused when it can be, trained otherwise.

Eq. 6.1 compares the step's transfer run with SAC from scratch on the same task and seeds.
That baseline is a pure function of what it is trained from, so it is identified by a
:func:`baseline_key` over exactly those inputs:

* the task spec (env id, env kwargs, reward variant);
* the seeds, stacked in one SAC;
* the part of the budget a scratch SAC reads (:data:`SCRATCH_BUDGET_FIELDS`) and the SAC
  settings it yields;
* the code version: a hash of the core's own source files (:func:`code_version`), so a
  changed trainer, env wrapper or evaluation never reuses an older result, and the versions
  of the libraries that compute a curve (torch, numpy, gymnasium, mujoco).

A step has its baseline, cheapest first (``workers.core.lifelong.step``):

1. ``reused`` from a :class:`BaselineStore` under the same key (another sequence, or an
   earlier delivery, trained it);
2. ``transfer-run``: the transfer run itself learned from scratch, because the knowledge base
   had no entry to transfer from (Algorithm 1 without a source is SAC on the same seeds,
   phase for phase: the same curves);
3. ``concurrent``: trained in a second process while the transfer run trains
   (``workers.core.lifelong.background``), so the step costs the longer of the two, not
   their sum;
4. ``trained``: trained here, after the transfer run.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from workers.core.child_process import available_cpus
from workers.core.envs import TaskSpec
from workers.core.run_info import package_versions
from workers.core.sac.events import Callback
from workers.core.stopping import StopCheck
from workers.core.transfer import TransferHooks, TransferRequest, run_transfer
from workers.core.transfer.budget import TransferBudget
from workers.core.transfer.simknot import SampledStart

BaselineSourceName = Literal["reused", "transfer-run", "concurrent", "trained"]

SCRATCH_BUDGET_FIELDS = (
    "sampling_steps", "transfer_steps", "total_steps", "eval_every", "eval_episodes",
)  # fmt: skip
"""What SAC from scratch reads of a budget (its phase boundaries, length and evaluations);
ReBA, model, FBO and shortlist settings never touch it."""

CONCURRENT_MIN_STEPS = 5_000
"""Shorter baselines are trained here: starting a second process (a fresh interpreter that
imports torch and the envs) costs a few seconds, more than such a training saves."""

CORE_DIR = Path(__file__).resolve().parents[1]

CURVE_PACKAGES = ("torch", "numpy", "gymnasium", "mujoco")
"""Libraries whose version can change a curve: part of a baseline's inputs."""


@functools.cache
def code_version(root: Path = CORE_DIR) -> str:
    """A hash of the core's Python sources: any edit to them is another version."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def baseline_inputs(
    spec: TaskSpec, seeds: Sequence[int], budget: TransferBudget, version: str
) -> dict[str, Any]:
    """Everything a scratch baseline is computed from, as plain JSON."""
    return {
        "task": spec.to_dict(),
        "seeds": [int(seed) for seed in seeds],
        "budget": {name: getattr(budget, name) for name in SCRATCH_BUDGET_FIELDS},
        "sac": dataclasses.asdict(budget.sac_config()),
        "code_version": version,
        "packages": {name: package_versions((name,))[name] for name in CURVE_PACKAGES},
    }


def baseline_key(inputs: dict[str, Any]) -> str:
    """The key of a baseline's inputs (:func:`baseline_inputs`): a SHA-256 of their JSON."""
    canonical = json.dumps(inputs, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode()).hexdigest()


@dataclass(frozen=True)
class StoredBaseline:
    """A scratch baseline's curves, under its key."""

    key: str
    inputs: dict[str, Any]
    steps: list[int]
    """Evaluation points (env steps)."""
    curves: np.ndarray
    """Mean evaluation return per seed, ``(seeds, points)``."""
    origin: dict[str, Any] = field(default_factory=dict)
    """Where it was trained (e.g. the sequence, step and service run ids that hold it)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (what a store keeps)."""
        return {
            "key": self.key, "inputs": self.inputs, "steps": self.steps,
            "curves": self.curves.tolist(), "origin": self.origin,
        }  # fmt: skip

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StoredBaseline:
        """Inverse of :meth:`to_dict`."""
        return cls(
            str(data["key"]), dict(data["inputs"]), [int(s) for s in data["steps"]],
            np.asarray(data["curves"], dtype=np.float64), dict(data.get("origin") or {}),
        )  # fmt: skip


@dataclass(frozen=True)
class StepBaseline:
    """The baseline a step compared with, and how it got it (the step's ``metrics.baseline``)."""

    steps: list[int]
    curves: np.ndarray
    source: BaselineSourceName
    key: str
    seconds: float
    """Wall time spent on it in this step (0 when it was reused)."""
    origin: dict[str, Any] = field(default_factory=dict)
    """For ``reused``: where the stored baseline came from."""
    ahead: bool = False
    """For ``concurrent``: it trained in the sequence's baseline lane, from before the step
    began (``workers.core.lifelong.ahead``)."""
    sampling_shared: bool = False
    """For ``concurrent``: it continued from its step's sampling phase instead of training
    that phase again (``workers.core.lifelong.shared_sampling``)."""

    def record(self) -> dict[str, Any]:
        """What the step's metrics say about it."""
        return {"source": self.source, "key": self.key, "seconds": round(self.seconds, 3),
                "origin": self.origin or None, "ahead": self.ahead,
                "sampling_shared": self.sampling_shared}  # fmt: skip


class BaselineStore(Protocol):
    """Where trained baselines are kept, to be reused by any step with the same key."""

    def find(self, key: str) -> StoredBaseline | None:
        """The baseline stored under ``key``, if any."""

    def keep(self, baseline: StoredBaseline) -> None:
        """Store ``baseline`` (a key already stored keeps its first baseline)."""


class FolderBaselines:
    """A :class:`BaselineStore` in a folder: one ``<key>.json`` per baseline.

    Written to a temporary name and renamed, so two runs sharing the folder never read a
    half-written file.
    """

    def __init__(self, directory: Path) -> None:
        self.directory = directory

    def find(self, key: str) -> StoredBaseline | None:
        """The baseline stored under ``key``, if any (an unreadable file counts as none)."""
        path = self.directory / f"{key}.json"
        try:
            stored = StoredBaseline.from_dict(json.loads(path.read_text()))
        except (OSError, ValueError, KeyError, TypeError):
            return None
        return stored if stored.key == key else None

    def keep(self, baseline: StoredBaseline) -> None:
        """Write ``baseline`` unless its key is stored already."""
        self.directory.mkdir(parents=True, exist_ok=True)
        path = self.directory / f"{baseline.key}.json"
        if path.exists():
            return
        partial = path.with_suffix(f".{os.getpid()}.partial")
        partial.write_text(json.dumps(baseline.to_dict()))
        partial.replace(path)


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/simknot/baselines`` (``~/.cache/simknot/baselines`` by default)."""
    cache_home = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache_home) / "simknot" / "baselines"


def spare_cores() -> int:
    """CPUs this process may use beyond its own (0 on a one-core machine)."""
    return max(available_cpus() - 1, 0)


def trains_concurrently(choice: bool | None, budget: TransferBudget) -> bool:
    """Whether a baseline is trained beside the transfer run (``choice`` ``None``: auto).

    Auto: when the machine has a spare core and the training is long enough to repay a
    second process's start (:data:`CONCURRENT_MIN_STEPS`).
    """
    if choice is not None:
        return choice
    return spare_cores() >= 1 and budget.total_steps >= CONCURRENT_MIN_STEPS


def train_from_scratch(
    spec: TaskSpec,
    budget: TransferBudget,
    seeds: Sequence[int],
    callback: Callback | None = None,
    should_stop: StopCheck | None = None,
    sampled: SampledStart | None = None,
) -> tuple[list[int], np.ndarray] | None:
    """SAC from scratch on ``seeds``: ``(steps, curves)``, or ``None`` if it was stopped.

    The one definition of a scratch baseline, here or in a second process. ``sampled``: its
    ``sampling`` phase, trained elsewhere (its step's: ``workers.core.lifelong.shared_sampling``).
    """
    scratch = run_transfer(
        TransferRequest(spec, [], "sac", budget, seeds, sampled=sampled),
        TransferHooks(callback=callback, should_stop=should_stop),
    )
    try:
        if scratch.stopped:
            return None
        return list(scratch.trainer.curve.steps), scratch.trainer.curve.mean_returns().T
    finally:
        scratch.trainer.close()
