"""Did the transferred policy carry any of the source's skill? Its episodes beside trivial ones.

During the transfer period (Algorithm 2, lines 3-6) each seed acts on the target with
``π_src(f⁻¹(g(s)))`` and its mapped actions. The learning curve cannot say whether that policy
carried anything: its evaluations score the target's own actor. The training episodes that ran
wholly inside the period can: they are the transferred policy's, from the first step to the
last. Beside them, two trivial policies on the same target task, each a way to score without
any skill:

* ``random``: uniform-random actions;
* ``constant``: the centre of the action space at every step. A collapsed alignment acts so
  (one action whatever the state), and where actions cost (HalfCheetah's control cost) a
  policy that merely acts less than a random one beats the random one without any skill.

The rule (beyond the seed, which never measures this): a seed's transferred policy
``beats_trivial`` when its episode returns are higher than *each* reference's by a one-sided
Welch t-test at p < 0.05 (the seed's significance level, Table 5.1); ``p_values`` holds the
larger of the two p. A seed with fewer than two episodes wholly inside the period is not
measured (``None``).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from scipy import stats

from workers.core.envs import TaskSpec
from workers.core.envs.factory import make_env
from workers.core.seeding import Stream, derive_seed

REFERENCE_EPISODES = 10
"""Episodes of each trivial reference (one set for every seed: they do not depend on the
target's run). Ten keep the standard error near a third of the spread at the cost of twenty
episodes, e.g. 20,000 env steps on HalfCheetah, about two seconds."""
SIGNIFICANCE = 0.05
SKILL_CHECK_KEY = 5_120_601
"""Splits the references' episodes off the evaluation stream of the first seed."""

Episode = tuple[int, float, int]
"""A training episode as a trainer records it: ``(env step at its end, return, length)``."""
Acting = Callable[[gym.spaces.Box], Callable[[], NDArray[Any]]]
"""Given the action space, a policy that ignores the state."""


def returns_within(episodes: Sequence[Episode], start: int, end: int) -> list[float]:
    """The returns of the episodes that ran wholly inside env steps ``(start, end]``."""
    return [float(ret) for step, ret, length in episodes if step - length >= start and step <= end]


def _uniform(space: gym.spaces.Box) -> Callable[[], NDArray[Any]]:
    return space.sample


def _centre(space: gym.spaces.Box) -> Callable[[], NDArray[Any]]:
    low, high = np.asarray(space.low, float), np.asarray(space.high, float)
    bounded = np.isfinite(low) & np.isfinite(high)
    centre = np.where(bounded, (low + high) / 2, 0.0).astype(space.dtype)
    return lambda: centre


REFERENCES: dict[str, Acting] = {"random": _uniform, "constant": _centre}
"""The trivial policies a transferred one has to beat, by name."""


def reference_returns(task: TaskSpec, acting: Acting, episodes: int, seed: int) -> list[float]:
    """Undiscounted returns of a state-blind policy on ``task``, seeded episode by episode.

    One env serves every episode: a seeded reset starts each afresh (MuJoCo compiles a model
    once, not once per episode).
    """
    env = make_env(task)
    act = acting(env.action_space)  # type: ignore[arg-type]
    returns = []
    try:
        for episode in range(episodes):
            episode_seed = derive_seed(seed, Stream.EVALUATION, SKILL_CHECK_KEY, episode)
            env.action_space.seed(episode_seed)
            env.reset(seed=episode_seed)
            total, done = 0.0, False
            while not done:
                _, reward, terminated, truncated, _ = env.step(act())
                total += float(reward)
                done = bool(terminated or truncated)
            returns.append(total)
    finally:
        env.close()
    return returns


def beats(returns: Sequence[float], reference: Sequence[float]) -> tuple[bool | None, float | None]:
    """Whether ``returns`` are higher than ``reference`` (one-sided Welch, p < 0.05), and p.

    ``(None, None)`` when either side has fewer than two values. Two constant samples
    (a zero spread on both sides, where the test is undefined) compare by their means, with
    no p.
    """
    if len(returns) < 2 or len(reference) < 2:
        return None, None
    a, b = np.asarray(returns, dtype=float), np.asarray(reference, dtype=float)
    if a.std() == 0 and b.std() == 0:
        return bool(a.mean() > b.mean()), None
    with warnings.catch_warnings():  # one constant side is fine for Welch; scipy warns anyway
        warnings.simplefilter("ignore", RuntimeWarning)
        p = float(stats.ttest_ind(a, b, equal_var=False, alternative="greater").pvalue)
    return p < SIGNIFICANCE, p


def beats_all(
    returns: Sequence[float], references: dict[str, list[float]]
) -> tuple[bool | None, float | None]:
    """Whether ``returns`` beat every reference, and the largest p of the tests."""
    verdicts = [beats(returns, reference) for reference in references.values()]
    if any(v is None for v, _ in verdicts):
        return None, None
    p_values = [p for _, p in verdicts if p is not None]
    return all(v for v, _ in verdicts), max(p_values) if p_values else None


@dataclass(frozen=True)
class SkillCheck:
    """The transferred policy's episodes of the transfer period, against trivial policies'."""

    period: tuple[int, int]
    """The transfer period, env steps ``(start, end]``."""
    returns: list[list[float]]
    """Per seed: the returns of its episodes wholly inside the period."""
    references: dict[str, list[float]]
    """Each trivial policy's returns on the same task (:data:`REFERENCES`)."""
    beats_trivial: list[bool | None]
    """Per seed: whether it beat every reference (``None``: fewer than two episodes)."""
    p_values: list[float | None]
    """Per seed: the larger p of its tests (``None`` where none could be computed)."""

    @property
    def measured(self) -> int:
        """How many seeds ran enough episodes inside the period to be tested."""
        return sum(b is not None for b in self.beats_trivial)

    @property
    def carried(self) -> int:
        """How many seeds' transferred policies beat every trivial policy."""
        return sum(b is True for b in self.beats_trivial)

    def warning(self) -> str | None:
        """One line when no measured seed's transferred policy beat the trivial policies."""
        if self.measured == 0 or self.carried > 0:
            return None
        tested = zip(self.returns, self.beats_trivial, strict=True)
        means = [f"{np.mean(r):.4g}" for r, verdict in tested if verdict is not None]
        references = ", ".join(
            f"{name} {np.mean(r):.4g} ± {np.std(r, ddof=1):.2g}"
            for name, r in self.references.items()
        )
        return (
            f"the transferred policy did no better than a trivial policy in the transfer period "
            f"(episode returns {', '.join(means)} per seed against {references}): "
            "the alignment carried none of the source's skill to this target"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON form, with per-seed means and each reference's mean and std."""
        return {
            "period": list(self.period),
            "returns": self.returns,
            "mean_returns": [float(np.mean(r)) if r else None for r in self.returns],
            "references": {
                name: {
                    "returns": r,
                    "mean": float(np.mean(r)),
                    "std": float(np.std(r, ddof=1)),
                }
                for name, r in self.references.items()
            },
            "beats_trivial": self.beats_trivial,
            "p_values": self.p_values,
            "seeds_measured": self.measured,
            "seeds_beating_trivial": self.carried,
            "warning": self.warning(),
        }


def check_transferred_skill(
    task: TaskSpec,
    episodes: Sequence[Sequence[Episode]],
    period: tuple[int, int],
    seed: int,
    reference_episodes: int = REFERENCE_EPISODES,
) -> SkillCheck:
    """Test each seed's transfer-period episodes against the trivial policies on ``task``.

    Args:
        task: The target task (a continuous action space).
        episodes: Per seed, its training episodes (``SACTrainer.episodes``).
        period: The transfer phase's env steps ``(start, end]``.
        seed: Seeds the references' episodes (the run's first seed).
        reference_episodes: Episodes of each reference, at least two.

    Raises:
        ValueError: fewer than two reference episodes (the test needs a spread).
    """
    if reference_episodes < 2:
        raise ValueError(f"a reference needs at least 2 episodes, not {reference_episodes}")
    references = {
        name: reference_returns(task, acting, reference_episodes, seed)
        for name, acting in REFERENCES.items()
    }
    returns = [returns_within(seed_episodes, *period) for seed_episodes in episodes]
    verdicts = [beats_all(r, references) for r in returns]
    return SkillCheck(
        period, returns, references, [v for v, _ in verdicts], [p for _, p in verdicts]
    )
