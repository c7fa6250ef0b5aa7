"""Forgetting, measured: re-evaluate stored policies on their own tasks (SPEC §1's goal).

After a lifelong step, every entry's stored policy is run again on the task it was learned
on, and its return ``P_i(T_j)`` is reported next to the return stored with the entry. The
entry's dataset is loaded too: an entry whose policy or data cannot be read fails loudly.
A discrete entry's greedy policy (its Q table's argmax) is evaluated the same way.

A stored policy never changes and its episodes reset with fixed seeds, so evaluating it again
gives the same return bit for bit. A lifelong run keeps a :class:`ForgettingMemo` across its
steps and evaluates each entry once: T tasks cost T evaluations, not T (T + 1) / 2. The files
are still read every step (an entry that became unreadable still fails loudly), and the memo
is keyed by their bytes, so an entry whose policy was replaced is evaluated anew.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from workers.core.envs import TaskSpec, make_env
from workers.core.knowledge.base import Q_TABLE, KnowledgeEntry
from workers.core.policies import Policy
from workers.core.seeding import Stream, derive_seed
from workers.core.stopping import StopCheck, StopPoller
from workers.core.tabular.qlearning import QLearningConfig, make_learner

FORGETTING_KEY = 1_000_003  # keeps these evaluation episodes apart from training's
POLICY_FILES = {"continuous": ("policy.pt", "policy.json"), "discrete": (Q_TABLE,)}
"""The files an entry's evaluation reads, by kind."""


@dataclass(frozen=True)
class ForgettingRecord:
    """One stored policy, evaluated again."""

    entry_id: str
    stored_return: float | None
    """The return the entry recorded when it was consolidated."""
    current_return: float
    """``P_i(T_j)``: the mean return of deterministic episodes now."""

    @property
    def change(self) -> float | None:
        """``current - stored`` (``None`` if nothing was stored)."""
        return None if self.stored_return is None else self.current_return - self.stored_return


@dataclass
class ForgettingMemo:
    """The returns of the policies a run has re-evaluated, keyed by everything that decides them.

    A key is the digest of the entry's policy files and task plus the episodes and seed (see
    the module docstring). ``evaluated`` and ``reused`` count what :func:`check_forgetting` did.
    """

    returns: dict[tuple[str, int, int], float] = field(default_factory=dict)
    evaluated: int = 0
    reused: int = 0


def evaluation_key(entry: KnowledgeEntry, episodes: int, seed: int) -> tuple[str, int, int]:
    """What decides an entry's re-evaluated return: its policy's bytes, its task, episodes, seed."""
    digest = hashlib.sha256(json.dumps(entry.meta["task"], sort_keys=True).encode())
    for name in POLICY_FILES[entry.kind]:
        digest.update(name.encode() + b"\0" + (entry.directory / name).read_bytes())
    return digest.hexdigest(), episodes, seed


def evaluate_policy(
    policy: Policy,
    task: TaskSpec,
    episodes: int,
    seed: int,
    should_stop: StopCheck | None = None,
) -> float:
    """The mean return of ``episodes`` deterministic episodes of ``policy`` on ``task``.

    Raises:
        StoppedError: ``should_stop`` (asked at most every ``POLL_SECONDS`` inside the
            episodes, which may never end under a huge time limit) said so.
    """
    returns = []
    env = make_env(task)
    poller = StopPoller(should_stop)
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=derive_seed(seed, Stream.EVALUATION, FORGETTING_KEY, episode))
            total, done = 0.0, False
            while not done:
                poller.check()
                obs, reward, terminated, truncated, _ = env.step(policy.act(obs))
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
    finally:
        env.close()
    return float(np.mean(returns))


def evaluate_q_table(
    q: np.ndarray,
    task: TaskSpec,
    episodes: int,
    seed: int,
    should_stop: StopCheck | None = None,
) -> float:
    """The mean return of ``episodes`` greedy episodes of a Q table on ``task``.

    Raises:
        StoppedError: ``should_stop`` said so (see ``QLearner.evaluate``).
    """
    learner = make_learner(task, [seed], QLearningConfig(eval_episodes=episodes), q_init=q)
    try:
        return float(learner.evaluate(should_stop).returns[0])
    finally:
        learner.close()


def check_forgetting(
    entries: Sequence[KnowledgeEntry],
    episodes: int,
    seed: int = 0,
    should_stop: StopCheck | None = None,
    memo: ForgettingMemo | None = None,
) -> list[ForgettingRecord]:
    """Re-evaluate every entry's policy on its own task.

    ``memo``: returns already evaluated (by an earlier step of the same run), reused instead
    of evaluated again; what this call evaluates is added to it.

    Raises:
        RuntimeError: an entry's policy or dataset cannot be loaded.
        StoppedError: ``should_stop`` said so during an evaluation.
    """
    records = []
    for entry in entries:
        task = TaskSpec.from_dict(entry.meta["task"])
        try:
            if entry.kind == "discrete":
                q = entry.q_table()
            else:
                entry.dataset()  # loading it is the check
                policy = entry.policy()
            key = None if memo is None else evaluation_key(entry, episodes, seed)
        except Exception as exc:  # a missing or corrupt file of any kind
            raise RuntimeError(
                f"knowledge-base entry {entry.id} cannot be loaded: {type(exc).__name__}: {exc}"
            ) from exc
        if memo is not None and key is not None and key in memo.returns:
            current = memo.returns[key]
            memo.reused += 1
        else:
            if entry.kind == "discrete":
                current = evaluate_q_table(q, task, episodes, seed, should_stop)
            else:
                current = evaluate_policy(policy, task, episodes, seed, should_stop)
            if memo is not None and key is not None:
                memo.returns[key] = current
                memo.evaluated += 1
        stored = entry.meta.get("final_return")
        records.append(
            ForgettingRecord(entry.id, None if stored is None else float(stored), current)
        )
    return records
