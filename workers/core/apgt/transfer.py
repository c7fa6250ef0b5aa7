"""APGT: PPO whose actor's advantage is biased by the most similar source critic's.

Zhang et al. (2024), as the seed describes it (§5.4.1, Fig. 5.5):

1. An archive ``A`` (a FIFO) keeps the latest trajectories of the target policy.
2. **Source selection**: the archive's states ``seq(s^T)`` are mapped into each source's
   state space (``m_i``, user-given: :mod:`workers.core.envs.mappings`) and valued by that
   source's critic; the source whose value sequence ``seq(V^S_i)`` is nearest in Euclidean
   distance to the target critic's ``seq(V^T)`` is chosen.
3. **Knowledge transfer**: the chosen source critic's advantage on the rollout's own
   transitions, ``A^S`` (GAE with ``V^S_i(m_i(s))`` in place of the target's values and the
   target's rewards), is added to the target's, ``A = A^T + w A^S``, for the actor's
   clipped objective; the target critic still regresses on its own returns.
4. Archive, selection and transfer repeat before every PPO update.

Each seed is an independent run: its own archive and its own choice. Unlike SimKnoT, APGT
reads which task an entry holds: the mapping is chosen by the entry's env id (the user-given
part of the method), and an entry without a critic or a mapping cannot be a source (it is
listed in ``APGTResult.skipped`` with the reason).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from workers.core.apgt.config import APGTConfig
from workers.core.envs import TaskSpec
from workers.core.envs.mappings import Mappings, StateMapping
from workers.core.knowledge import KnowledgeEntry
from workers.core.knowledge.critic import StateValue
from workers.core.ppo import PPOConfig, PPOTrainer, Rollout, generalized_advantages
from workers.core.sac.events import Callback
from workers.core.stopping import StopCheck
from workers.core.transfer.budget import TransferBudget


@dataclass(frozen=True)
class APGTSource:
    """A knowledge-base entry as APGT sees it: its critic behind its state mapping."""

    entry_id: str
    critic: StateValue
    mapping: StateMapping

    def values(self, target_obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """``V^S(m(s))`` of target observations ``(n, |S_target|)``."""
        return self.critic(self.mapping(target_obs))


@dataclass(frozen=True)
class Selection:
    """One source selection of one seed."""

    step: int
    """The target env step it was made at."""
    seed_index: int
    chosen: str
    distances: dict[str, float]
    """Entry id → ``‖seq(V^S) - seq(V^T)‖₂`` over the archive's states."""
    n_states: int


class Archive:
    """Per seed, a FIFO of the latest target trajectories' states."""

    def __init__(self, n_seeds: int, config: APGTConfig) -> None:
        self.config = config
        self.finished: list[deque[NDArray[np.float32]]] = [
            deque(maxlen=config.archive_episodes) for _ in range(n_seeds)
        ]
        self.current: list[list[NDArray[np.float32]]] = [[] for _ in range(n_seeds)]

    def extend(self, rollout: Rollout) -> None:
        """Add a rollout's states, closing each trajectory where its episode ended."""
        dones = rollout.dones
        for s in range(dones.shape[0]):
            start = 0
            for end in map(int, np.flatnonzero(dones[s])):
                self.current[s].append(rollout.obs[s, start : end + 1])
                self.finished[s].append(np.concatenate(self.current[s]))
                self.current[s], start = [], end + 1
            if start < dones.shape[1]:
                self.current[s].append(rollout.obs[s, start:])

    def states(self, seed_index: int) -> NDArray[np.float32]:
        """The archive's states, oldest first (the unfinished trajectory if none ended)."""
        parts = list(self.finished[seed_index]) or self.current[seed_index]
        states = np.concatenate(parts) if parts else np.zeros((0, 0), np.float32)
        return states[-self.config.archive_states :]


def select_source(
    target_values: NDArray[np.floating], states: NDArray[np.floating], sources: Sequence[APGTSource]
) -> tuple[int, dict[str, float]]:
    """The source whose critic's value sequence is nearest the target critic's.

    Args:
        target_values: ``seq(V^T)``, the target critic's values of ``states``, ``(n,)``.
        states: ``seq(s^T)``, the archive's target states, ``(n, |S_target|)``.
        sources: The candidates.

    Returns:
        The chosen source's index and every source's Euclidean distance.
    """
    distances = {
        source.entry_id: float(np.linalg.norm(source.values(states) - target_values))
        for source in sources
    }
    best = min(range(len(sources)), key=lambda i: distances[sources[i].entry_id])
    return best, distances


def source_advantages(
    rollout: Rollout, seed_index: int, source: APGTSource, gamma: float, gae_lambda: float
) -> NDArray[np.float32]:
    """``A^S``: GAE of one seed's rollout with the source critic's values, ``(T,)``."""
    s = seed_index
    values = source.values(rollout.obs[s])
    next_values = source.values(rollout.next_obs[s])
    advantages = generalized_advantages(
        rollout.rewards[s : s + 1], values[None], next_values[None],
        rollout.terminated[s : s + 1], rollout.dones[s : s + 1], gamma, gae_lambda,
    )  # fmt: skip
    one_seed: NDArray[np.float32] = advantages[0]
    return one_seed


@dataclass
class APGTShaping:
    """The advantage hook of :meth:`PPOTrainer.train`: archive, select, add ``w A^S``."""

    trainer: PPOTrainer
    sources: Sequence[APGTSource]
    config: APGTConfig
    selections: list[Selection] = field(default_factory=list)
    _archive: Archive | None = None
    _chosen: list[int] = field(default_factory=list)
    _rollouts: int = 0

    def __call__(self, rollout: Rollout) -> NDArray[np.float32]:
        """The source advantages to add to this rollout's, ``(S, T)``."""
        trainer, n_seeds = self.trainer, rollout.rewards.shape[0]
        if self._archive is None:
            self._archive, self._chosen = Archive(n_seeds, self.config), [0] * n_seeds
        self._archive.extend(rollout)
        if self._rollouts % self.config.select_every == 0:
            for s in range(n_seeds):
                states = self._archive.states(s)
                target_values = trainer.agent.seed_values(s, states)
                best, distances = select_source(target_values, states, self.sources)
                self._chosen[s] = best
                self.selections.append(
                    Selection(trainer.num_steps, s, self.sources[best].entry_id, distances,
                              len(states))
                )  # fmt: skip
        self._rollouts += 1
        cfg = trainer.config
        shaped = np.stack([
            source_advantages(rollout, s, self.sources[self._chosen[s]], cfg.gamma, cfg.gae_lambda)
            for s in range(n_seeds)
        ])  # fmt: skip
        return (self.config.source_weight * shaped).astype(np.float32)


@dataclass
class APGTResult:
    """A finished (or stopped) APGT run."""

    trainer: PPOTrainer
    config: APGTConfig
    sources: list[str]
    """Entry ids that could be sources (a critic and a mapping)."""
    skipped: dict[str, str]
    """Entry id → why it could not be a source."""
    selections: list[Selection]
    stopped: bool

    def chosen(self) -> list[str | None]:
        """Per seed, the source its last selection chose (``None``: no source)."""
        last: list[str | None] = [None] * self.trainer.n_seeds
        for selection in self.selections:
            last[selection.seed_index] = selection.chosen
        return last

    def summary(self) -> dict[str, Any]:
        """JSON summary: the sources, every selection, the learning curve."""
        curve = self.trainer.curve
        return {
            "method": "apgt",
            "seeds": self.trainer.seeds,
            "ppo": self.trainer.config.to_dict(),
            "apgt": self.config.to_dict(),
            "sources": self.sources,
            "skipped": self.skipped,
            "selections": [vars(s) for s in self.selections],
            "chosen_entry": self.chosen(),
            "curve": {"steps": curve.steps, "mean_returns": curve.mean_returns().tolist()},
            "stopped": self.stopped,
        }


def apgt_sources(
    task: TaskSpec, target_dim: int, entries: Sequence[KnowledgeEntry], mappings: Mappings
) -> tuple[list[APGTSource], dict[str, str]]:
    """The entries that can be APGT sources, and why each other one cannot."""
    sources, skipped = [], {}
    for entry in entries:
        if entry.kind != "continuous":
            skipped[entry.id] = "a discrete entry (APGT transfers between continuous tasks)"
            continue
        critic = entry.critic()
        if critic is None:
            skipped[entry.id] = "no critic (consolidated before entries kept one)"
            continue
        source_env = str(entry.meta["task"]["env_id"])
        source_dim = int(entry.meta["env"]["observation_space"]["shape"][0])
        try:
            mapping = mappings.mapping(task.env_id, source_env, (target_dim, source_dim))
        except (KeyError, ValueError) as exc:
            skipped[entry.id] = f"no state mapping: {exc}"
            continue
        sources.append(APGTSource(entry.id, critic, mapping))
    return sources, skipped


def run_apgt(
    task: TaskSpec,
    entries: Sequence[KnowledgeEntry],
    budget: TransferBudget,
    seeds: Sequence[int],
    ppo_config: PPOConfig | None = None,
    config: APGTConfig | None = None,
    mappings: Mappings | None = None,
    callback: Callback | None = None,
    should_stop: StopCheck | None = None,
) -> APGTResult:
    """Learn ``task`` with APGT for ``budget.total_steps`` against the entries.

    With no usable source it is plain PPO (``sources`` is empty, ``skipped`` says why).

    Args:
        task: The target task.
        entries: The knowledge base's entries.
        budget: Its ``total_steps``, ``eval_every`` and ``eval_episodes`` are read.
        seeds: Target seeds, stacked in one PPO.
        ppo_config: PPO settings (the PPO paper's MuJoCo ones by default); evaluation
            cadence comes from the budget.
        config: APGT's own settings.
        mappings: The state mappings (the packaged file by default).
        callback: Receives training events.
        should_stop: Cooperative cancel.
    """
    config = config or APGTConfig()
    base = ppo_config or PPOConfig()
    ppo = PPOConfig(**{**base.to_dict(), "eval_every": budget.eval_every,
                       "eval_episodes": budget.eval_episodes})  # fmt: skip
    trainer = PPOTrainer(task, seeds, ppo)
    sources, skipped = apgt_sources(task, trainer.obs_dim, entries, mappings or Mappings.load())
    shaping = APGTShaping(trainer, sources, config) if sources else None
    segment = trainer.train(
        budget.total_steps, callback=callback, should_stop=should_stop, shaping=shaping
    )
    return APGTResult(
        trainer, config, [s.entry_id for s in sources], skipped,
        [] if shaping is None else shaping.selections, segment.stopped,
    )  # fmt: skip
