"""An offline knowledge base: a folder of entries, the layout the artifact store holds too.

::

    <kb>/entries/<entry id>/
        entry.json               id, ordinal, task (bookkeeping only: selection never reads
                                 it), spaces, n_transitions, n_stored, final_return,
                                 memory_bytes, disk_bytes, created_at
        dataset.npz              the task's replay data (workers.core.dataset), at most
                                 MAX_TRANSITIONS rows (workers.core.knowledge.subsample)
        policy.pt, policy.json   the trained policy (state_dict + config)
        neighbours_states.npz    k-NN index of the normalised states (Eq. 5.11)
        neighbours_actions.npz   k-NN index of the normalised actions
        models.pt, models.json   R̂_X ("reward") and Φ̂_X ("transition") of Eq. 5.12
        critic.pt, critic.json   V(s) of the policy (workers.core.knowledge.critic), when the
                                 consolidation had its value estimates (APGT reads it)
        q_critics.pt, .json      a SAC policy's twin Q critics and temperature
                                 (workers.core.sac.source_agent): what a warm start
                                 continues from; absent in entries made before them

A discrete task's entry (Chapter 4, ``"kind": "discrete"`` in ``entry.json``) holds its learned
Q table instead, ``q_table.npy`` (``|S| × |A|``). A target is only compared with entries of its
own kind.

An entry is written into a temporary folder and renamed into place, so a reader never sees a
half-written entry. Everything an entry needs as a *source* (neighbours, models) is computed
once, when it is consolidated, not once per target.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from workers.core.dataset import Dataset, DatasetBounds
from workers.core.envs import TaskSpec
from workers.core.envs.factory import EnvInfo
from workers.core.knowledge.critic import CRITIC, CRITIC_RECORD, StateValue, fit_state_value
from workers.core.knowledge.prepared import PreparedData, prepare
from workers.core.knowledge.subsample import MAX_TRANSITIONS, reward_stratified_rows
from workers.core.models.regression import ModelConfig, Regressors, train_models
from workers.core.policies import Policy, load_policy
from workers.core.reba.neighbours import NeighbourIndex
from workers.core.sac.source_agent import SourceAgent
from workers.core.stopping import StopCheck, StoppedError

SOURCE_MODELS = "models"
Q_TABLE = "q_table.npy"
ENTRY_KINDS = ("continuous", "discrete")


@dataclass(frozen=True)
class KnowledgeEntry:
    """One stored task: what SimKnoT transfers from."""

    directory: Path

    @cached_property
    def meta(self) -> dict[str, Any]:
        """The contents of ``entry.json``."""
        meta: dict[str, Any] = json.loads((self.directory / "entry.json").read_text())
        return meta

    @property
    def id(self) -> str:
        """The entry's id (its folder name)."""
        return str(self.meta["id"])

    @property
    def env_id(self) -> str:
        """The id of the task's environment (``meta["task"]["env_id"]``)."""
        return str(self.meta["task"]["env_id"])

    @property
    def kind(self) -> str:
        """``"continuous"`` (a policy and its data) or ``"discrete"`` (a Q table)."""
        return str(self.meta.get("kind", "continuous"))

    def q_table(self) -> np.ndarray:
        """The stored Q table of a discrete entry, ``(|S|, |A|)``."""
        table: np.ndarray = np.load(self.directory / Q_TABLE, allow_pickle=False)
        return table

    def dataset(self) -> Dataset:
        """The stored replay data."""
        return Dataset.load(self.directory / "dataset.npz")

    def policy(self) -> Policy:
        """The stored policy (SAC's, or PPO's for an APGT run)."""
        return load_policy(self.directory)

    def prepared(self, neighbours: bool = True) -> PreparedData:
        """The normalised dataset with its stored neighbour indices.

        ``neighbours=False`` leaves the indices out (and unread): for an alignment that never
        reads Eq. 5.11's neighbours.
        """
        if not neighbours:
            return prepare(self.dataset(), index=False)
        return prepare(
            self.dataset(),
            state_neighbours=NeighbourIndex.load(self.directory / "neighbours_states.npz"),
            action_neighbours=NeighbourIndex.load(self.directory / "neighbours_actions.npz"),
        )

    def bounds(self) -> DatasetBounds:
        """The normalisation bounds of the stored data (read without the data)."""
        bounds = Dataset.load_bounds(self.directory / "dataset.npz")
        assert bounds is not None, "an entry's dataset always has bounds"
        return bounds

    def source_models(self) -> Regressors:
        """``R̂_X`` (``reward``) and ``Φ̂_X`` (``transition``)."""
        return Regressors.load(self.directory, SOURCE_MODELS)

    def critic(self) -> StateValue | None:
        """The policy's state-value critic (``None``: consolidated without one)."""
        if not (self.directory / f"{CRITIC}.json").exists():
            return None
        return StateValue.load(self.directory)

    def q_critics(self) -> SourceAgent | None:
        """The SAC policy's twin Q critics and temperature (``None``: not kept)."""
        if not SourceAgent.exists(self.directory):
            return None
        return SourceAgent.load(self.directory)


def train_source_models(
    data: PreparedData,
    config: ModelConfig,
    seed: int,
    should_stop: StopCheck | None = None,
    on_epoch: Callable[[int, int], None] | None = None,
) -> Regressors:
    """Fit a source's reward and transition models on its normalised data.

    ``on_epoch`` is told (epochs done, most epochs) as :func:`train_models` runs.

    Raises:
        StoppedError: ``should_stop`` said so before the models were fitted.
    """
    models, history = train_models(
        data.state_action(),
        {"reward": data.rewards, "transition": data.next_obs},
        config,
        seed,
        should_stop,
        on_epoch,
    )
    if history.stopped:
        raise StoppedError("fitting the source models was stopped")
    return models


def _critic(
    data: Dataset,
    values: NDArray[np.floating],
    config: ModelConfig,
    seed: int,
    should_stop: StopCheck | None,
) -> StateValue:
    """The stored rows' values distilled into the entry's critic."""
    assert data.bounds is not None  # prepare() refuses data without bounds
    return fit_state_value(data.obs, values, data.bounds.obs, config, seed, should_stop)


def memory_bytes(data: PreparedData, models: Regressors) -> int:
    """Bytes a worker holds in RAM to use an entry as a source.

    Its prepared arrays, its neighbour indices and its models' parameters.
    """
    arrays: list[np.ndarray] = [data.obs, data.actions, data.rewards, data.next_obs]
    for index in (data.state_neighbours, data.action_neighbours):
        if index is not None:
            arrays += [index.indices, index.cos_d]
    flat = models.nets.flat
    return int(sum(a.nbytes for a in arrays) + flat.numel() * flat.element_size())


class KnowledgeBase:
    """A folder of :class:`KnowledgeEntry`, in the order they were consolidated."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)

    def entries(self, kind: str | None = None) -> list[KnowledgeEntry]:
        """Every complete entry (of ``kind``, if given), oldest first."""
        root = self.directory / "entries"
        if not root.is_dir():
            return []
        found = [
            KnowledgeEntry(p)
            for p in root.iterdir()
            if p.is_dir() and (p / "entry.json").exists() and not p.name.startswith(".")
        ]
        if kind is not None:
            found = [e for e in found if e.kind == kind]
        return sorted(found, key=lambda e: (e.meta["ordinal"], e.id))

    def _store(self, meta: dict[str, Any], write: Any) -> KnowledgeEntry:
        """Write an entry into a temporary folder (``write(folder)``), then rename it in."""
        ordinal = len(self.entries())
        entry_id = f"{ordinal:03d}-{uuid.uuid4().hex[:8]}"
        root = self.directory / "entries"
        tmp = root / f".{entry_id}.tmp"
        tmp.mkdir(parents=True)
        try:
            write(tmp)
            meta = {"id": entry_id, "ordinal": ordinal, **meta}
            meta["disk_bytes"] = sum(f.stat().st_size for f in tmp.rglob("*") if f.is_file())
            meta.setdefault("created_at", datetime.now(UTC).isoformat())
            (tmp / "entry.json").write_text(json.dumps(meta, indent=2))
            os.replace(tmp, root / entry_id)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return KnowledgeEntry(root / entry_id)

    def add_q_table(
        self,
        q: np.ndarray,
        task: TaskSpec,
        env_info: EnvInfo,
        final_return: float | None,
        n_transitions: int,
        seed: int = 0,
        extra: dict[str, Any] | None = None,
    ) -> KnowledgeEntry:
        """Consolidate a learned discrete task: its Q table (Chapter 4).

        Args:
            q: The learned table, ``(|S|, |A|)``, finite.
            task: Its spec (kept for people; selection never uses it).
            env_info: Its spaces.
            final_return: The greedy policy's evaluation return when stored.
            n_transitions: Env steps the table was learned from.
            seed: The seed that learned it.
            extra: More JSON-able facts to keep in ``entry.json``.
        """
        table = np.asarray(q, dtype=np.float64)
        if table.ndim != 2 or not np.isfinite(table).all():
            raise ValueError("a Q table is a finite |S| x |A| matrix")
        meta = {
            "kind": "discrete",
            "task": task.to_dict(),
            "env": env_info.to_dict(),
            "n_states": int(table.shape[0]),
            "n_actions": int(table.shape[1]),
            "n_transitions": int(n_transitions),
            "final_return": None if final_return is None else float(final_return),
            "seed": int(seed),
            **(extra or {}),
        }
        return self._store(meta, lambda folder: np.save(folder / Q_TABLE, table))

    def entry(self, entry_id: str) -> KnowledgeEntry:
        """The entry with ``entry_id``."""
        path = self.directory / "entries" / entry_id
        if not (path / "entry.json").exists():
            raise KeyError(f"no entry {entry_id!r} in {self.directory}")
        return KnowledgeEntry(path)

    def add(
        self,
        dataset: Dataset,
        policy: Policy,
        task: TaskSpec,
        env_info: EnvInfo,
        final_return: float | None,
        model_config: ModelConfig | None = None,
        k: int = 2,
        seed: int = 0,
        extra: dict[str, Any] | None = None,
        should_stop: StopCheck | None = None,
        max_transitions: int | None = MAX_TRANSITIONS,
        state_values: NDArray[np.floating] | None = None,
        source_agent: SourceAgent | None = None,
    ) -> KnowledgeEntry:
        """Consolidate a learned task: index its data, fit its models, store it all.

        A dataset longer than ``max_transitions`` is stored as its reward-stratified
        subsample (:mod:`workers.core.knowledge.subsample`); ``entry.json`` says so
        (``n_transitions`` learned from, ``n_stored`` kept, ``subsample``).

        Args:
            dataset: The task's whole replay data (with bounds).
            policy: Its trained policy.
            task: Its spec (kept for people; selection never uses it).
            env_info: Its spaces.
            final_return: The policy's evaluation return when stored (to check forgetting).
            model_config: Settings of the source models (Table A.1 by default).
            k: Neighbours per point in the stored indices.
            seed: Seeds the models.
            extra: More JSON-able facts to keep in ``entry.json``.
            should_stop: Asked while indexing and fitting (both take long on a big dataset).
            max_transitions: Transitions kept at most (``None``: all).
            state_values: The policy's value of each row's state (``sac_policy_values``):
                distilled into the entry's critic (none without them).
            source_agent: A SAC policy's Q critics and temperature (for warm starts).

        Raises:
            StoppedError: ``should_stop`` said so; nothing was stored.
        """
        if state_values is not None and len(state_values) != len(dataset):
            raise ValueError(f"{len(state_values)} state values for {len(dataset)} rows")
        stored, subsample, values = dataset, None, state_values
        if max_transitions is not None and len(dataset) > max_transitions:
            rows = reward_stratified_rows(dataset.rewards, max_transitions)
            stored = dataset.take(rows)
            values = None if state_values is None else np.asarray(state_values)[rows]
            subsample = {"rule": "reward-stratified", "of": len(dataset), "kept": len(stored)}
        data = prepare(stored, k, should_stop=should_stop)
        config = model_config or ModelConfig()
        models = train_source_models(data, config, seed, should_stop)
        critic = None if values is None else _critic(stored, values, config, seed, should_stop)

        def write(folder: Path) -> None:
            stored.save(folder / "dataset.npz")
            policy.save(folder)
            assert data.state_neighbours is not None and data.action_neighbours is not None
            data.state_neighbours.save(folder / "neighbours_states.npz")
            data.action_neighbours.save(folder / "neighbours_actions.npz")
            models.save(folder, SOURCE_MODELS)
            for part in (critic, source_agent):
                if part is not None:
                    part.save(folder)

        meta = {
            "kind": "continuous",
            "task": task.to_dict(),
            "env": env_info.to_dict(),
            "n_transitions": len(dataset),
            "n_stored": len(stored),
            "subsample": subsample,
            "memory_bytes": memory_bytes(data, models),
            "final_return": None if final_return is None else float(final_return),
            "mean_reward": float(np.mean(dataset.rewards)) if len(dataset) else None,
            "critic": None if critic is None else CRITIC_RECORD,
            "q_critics": source_agent is not None,
            **(extra or {}),
        }
        return self._store(meta, write)
