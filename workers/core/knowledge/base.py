"""An offline knowledge base: a folder of entries, the layout the artifact store holds too.

::

    <kb>/entries/<entry id>/
        entry.json               id, ordinal, task (bookkeeping only: selection never reads
                                 it), spaces, n_transitions, final_return, created_at
        dataset.npz              the task's whole replay data (workers.core.dataset)
        policy.pt, policy.json   the trained policy (state_dict + config)
        neighbours_states.npz    k-NN index of the normalised states (Eq. 5.11)
        neighbours_actions.npz   k-NN index of the normalised actions
        models.pt, models.json   R̂_X ("reward") and Φ̂_X ("transition") of Eq. 5.12

An entry is written into a temporary folder and renamed into place, so a reader never sees a
half-written entry. Everything an entry needs as a *source* (neighbours, models) is computed
once, when it is consolidated, not once per target.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from workers.core.dataset import Dataset
from workers.core.envs import TaskSpec
from workers.core.envs.factory import EnvInfo
from workers.core.knowledge.prepared import PreparedData, prepare
from workers.core.models.regression import ModelConfig, Regressors, train_models
from workers.core.reba.neighbours import NeighbourIndex
from workers.core.sac.policy import GaussianPolicy

SOURCE_MODELS = "models"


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

    def dataset(self) -> Dataset:
        """The stored replay data."""
        return Dataset.load(self.directory / "dataset.npz")

    def policy(self) -> GaussianPolicy:
        """The stored policy."""
        return GaussianPolicy.load(self.directory)

    def prepared(self) -> PreparedData:
        """The normalised dataset with its stored neighbour indices."""
        return prepare(
            self.dataset(),
            state_neighbours=NeighbourIndex.load(self.directory / "neighbours_states.npz"),
            action_neighbours=NeighbourIndex.load(self.directory / "neighbours_actions.npz"),
        )

    def source_models(self) -> Regressors:
        """``R̂_X`` (``reward``) and ``Φ̂_X`` (``transition``)."""
        return Regressors.load(self.directory, SOURCE_MODELS)


def train_source_models(data: PreparedData, config: ModelConfig, seed: int) -> Regressors:
    """Fit a source's reward and transition models on its normalised data."""
    models, _ = train_models(
        data.state_action(), {"reward": data.rewards, "transition": data.next_obs}, config, seed
    )
    return models


class KnowledgeBase:
    """A folder of :class:`KnowledgeEntry`, in the order they were consolidated."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)

    def entries(self) -> list[KnowledgeEntry]:
        """Every complete entry, oldest first."""
        root = self.directory / "entries"
        if not root.is_dir():
            return []
        found = [
            KnowledgeEntry(p)
            for p in root.iterdir()
            if p.is_dir() and (p / "entry.json").exists() and not p.name.startswith(".")
        ]
        return sorted(found, key=lambda e: (e.meta["ordinal"], e.id))

    def entry(self, entry_id: str) -> KnowledgeEntry:
        """The entry with ``entry_id``."""
        path = self.directory / "entries" / entry_id
        if not (path / "entry.json").exists():
            raise KeyError(f"no entry {entry_id!r} in {self.directory}")
        return KnowledgeEntry(path)

    def add(
        self,
        dataset: Dataset,
        policy: GaussianPolicy,
        task: TaskSpec,
        env_info: EnvInfo,
        final_return: float | None,
        model_config: ModelConfig | None = None,
        k: int = 2,
        seed: int = 0,
        extra: dict[str, Any] | None = None,
    ) -> KnowledgeEntry:
        """Consolidate a learned task: index its data, fit its models, store it all.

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
        """
        data = prepare(dataset, k)
        models = train_source_models(data, model_config or ModelConfig(), seed)
        ordinal = len(self.entries())
        entry_id = f"{ordinal:03d}-{uuid.uuid4().hex[:8]}"
        root = self.directory / "entries"
        tmp = root / f".{entry_id}.tmp"
        tmp.mkdir(parents=True)
        try:
            dataset.save(tmp / "dataset.npz")
            policy.save(tmp)
            assert data.state_neighbours is not None and data.action_neighbours is not None
            data.state_neighbours.save(tmp / "neighbours_states.npz")
            data.action_neighbours.save(tmp / "neighbours_actions.npz")
            models.save(tmp, SOURCE_MODELS)
            meta = {
                "id": entry_id,
                "ordinal": ordinal,
                "task": task.to_dict(),
                "env": env_info.to_dict(),
                "n_transitions": len(dataset),
                "final_return": None if final_return is None else float(final_return),
                "mean_reward": float(np.mean(dataset.rewards)) if len(dataset) else None,
                "created_at": datetime.now(UTC).isoformat(),
                **(extra or {}),
            }
            (tmp / "entry.json").write_text(json.dumps(meta, indent=2))
            os.replace(tmp, root / entry_id)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return KnowledgeEntry(root / entry_id)
