"""The target judges the candidates: each acts one episode, and the best one is kept, if any.

Eq. 5.12 compares reward models through the maps; it cannot tell whether a source policy acts
well through them (a map can score as the identity does and feed the policy meaningless
states: ``docs/results.md``). Before the transfer period, each seed therefore lets its best
``k`` candidates by Eq. 5.12 (:func:`workers.core.transfer.plan.candidates`) act on its own
training env, one after the other, and its own deterministic policy too:

* each gets a *window* of ``window_steps`` env steps that starts with a fresh episode; its
  return is that of the window's first episode (cut at the window's end if it lasts longer,
  the same cap for every candidate and for the seed's own policy);
* every step is a real step of the target: its transitions go to the replay buffer, the
  target SAC keeps updating, and the steps count in the run's env steps and curves;
* the seed keeps the candidate with the highest return if it beats its own policy's; when
  none does, the seed transfers nothing (the guard: no source is better than none).

Every candidate's return is recorded beside its Eq. 5.12 score (:class:`Verdict`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from workers.core.sac import Callback, SACTrainer
from workers.core.sac.events import BehaviourPolicy
from workers.core.stopping import StopCheck
from workers.core.transfer.plan import TransferPlan
from workers.core.transfer.skill_ratio import SkillRatio, random_return, window_source_return


@dataclass(frozen=True)
class JudgedCandidate:
    """One candidate's Eq. 5.12 score and the return it reached on the target."""

    entry_id: str
    mapping: str
    score: float
    episode_return: float
    skill_ratio: float | None = None
    """``(episode_return − R_random) / (R_source − R_random)`` with the random policy's
    and the source's own returns cut to the same window
    (:mod:`workers.core.transfer.skill_ratio`); ``None``: not measured."""


@dataclass(frozen=True)
class Verdict:
    """What the judge saw for one seed, and what it kept."""

    own_return: float
    """The seed's own deterministic policy, in its window."""
    candidates: list[JudgedCandidate]
    """Best Eq. 5.12 score first."""
    chosen: int | None
    """Index into ``candidates`` of the one kept (``None``: none beat the seed's own)."""

    @property
    def refused(self) -> bool:
        """Whether the seed transfers nothing."""
        return self.chosen is None

    @property
    def chosen_return(self) -> float | None:
        """The kept candidate's return on the target (``None``: none kept)."""
        return None if self.chosen is None else self.candidates[self.chosen].episode_return

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "own_return": self.own_return,
            "candidates": [vars(c) for c in self.candidates],
            "chosen": self.chosen,
            "refused": self.refused,
        }


def _random_reference(trainer: SACTrainer, window_steps: int) -> float:
    """``R_random`` on the target, episodes cut at the window (seeded by the first seed)."""
    return random_return(trainer.task, trainer.seeds[0], window_steps)


def _skill(
    plan: TransferPlan, episode_return: float, random: float, window: int, trainer: SACTrainer
) -> float | None:
    """A judged candidate's skill ratio (``None``: the entry records no return of its own)."""
    own = plan.entry.meta.get("final_return")
    if own is None:
        return None
    limit = trainer.env_info.max_episode_steps
    source = window_source_return(float(own), window, limit)
    return SkillRatio(episode_return, random, source).ratio


def first_return_since(episodes: Sequence[tuple[int, float, int]], start: int) -> float:
    """The return of the first episode that began at or after env step ``start``."""
    for end, episode_return, length in episodes:
        if end - length >= start:
            return float(episode_return)
    raise ValueError(f"no episode began at or after step {start}")


def _per_seed(behaviours: Sequence[BehaviourPolicy]) -> BehaviourPolicy:
    def act(obs: NDArray[np.float32]) -> NDArray[np.float32]:
        return np.concatenate(
            [np.asarray(b(obs[i : i + 1]), np.float32) for i, b in enumerate(behaviours)]
        )

    return act


def judge(
    trainer: SACTrainer,
    candidates: Sequence[Sequence[TransferPlan]],
    window_steps: int,
    callback: Callback | None = None,
    should_stop: StopCheck | None = None,
    on_window: Callable[[int, int], None] | None = None,
) -> list[Verdict] | None:
    """Let each seed's candidates act a window each, then its own policy; keep the best.

    Args:
        trainer: The target's SAC, where its sampling phase left it.
        candidates: Per seed, the candidates to try, in order (every seed the same count;
            a seed with fewer tries its own policy in the windows it lacks).
        window_steps: Env steps per window (its first episode is the one scored).
        callback: Receives the windows' training events (phase ``judging``).
        should_stop: Asked inside every window.
        on_window: Told (windows done, windows in all) as the windows end.

    Returns:
        One verdict per seed, or ``None`` if stopped.
    """
    if window_steps < 1:
        raise ValueError("a judge's window needs at least one env step")
    own = trainer.deterministic_behaviour()
    n_windows = 1 + max((len(c) for c in candidates), default=0)
    returns = np.full((trainer.n_seeds, n_windows), -np.inf)
    for window in range(n_windows):
        trainer.end_episodes(callback)
        start = trainer.num_steps
        if window == 0:
            behaviour = own
        else:
            behaviour = _per_seed([
                cands[window - 1].guide if window - 1 < len(cands) else own
                for cands in candidates
            ])  # fmt: skip
        segment = trainer.train(
            window_steps, behaviour=behaviour, callback=callback, should_stop=should_stop,
            phase="judging",
        )  # fmt: skip
        trainer.end_episodes(callback)
        if segment.stopped:
            return None
        for i, episodes in enumerate(trainer.episodes):
            returns[i, window] = first_return_since(episodes, start)
        if on_window is not None:
            on_window(window + 1, n_windows)
    verdicts = []
    reference = _random_reference(trainer, window_steps)
    for i, cands in enumerate(candidates):
        judged = [
            JudgedCandidate(
                plan.entry.id, plan.mapping, plan.score, float(returns[i, j + 1]),
                _skill(plan, float(returns[i, j + 1]), reference, window_steps, trainer),
            )
            for j, plan in enumerate(cands)
        ]  # fmt: skip
        best = max(range(len(judged)), key=lambda j: judged[j].episode_return, default=None)
        beats = best is not None and judged[best].episode_return > returns[i, 0]
        verdicts.append(Verdict(float(returns[i, 0]), judged, best if beats else None))
    return verdicts
