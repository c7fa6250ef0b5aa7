"""Tabular Q-learning with the seed's schedules (Section 4.3.1), one Q table per seed.

From scratch, the learning rate and ε fall linearly from 0.95 to 0.01 over the run; after a
transfer (Section 4.2) they fall from 0.5 and 0.25 to 0.01. Every ``eval_every`` training
episodes, ``eval_episodes`` greedy episodes give a point of the learning curve (the seed: 10
every 100, over 300,000 episodes). Episodes run in the compiled kernels of
:mod:`workers.core.tabular.kernels` when the task has a kernel model, else in a plain loop over
the Gymnasium env (any discrete or discretised task), with the same algorithm.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import gymnasium as gym
import numpy as np

from workers.core.envs import TaskSpec, make_env
from workers.core.seeding import Stream, derive_seed
from workers.core.stopping import StopCheck, StoppedError, StopPoller
from workers.core.tabular import kernels
from workers.core.tabular.model import TabularModel, episode_cap, tabular_model

run_compiled = cast(Callable[..., int], kernels.run_episodes)
"""The compiled episode loop (typed for mypy: numba's dispatcher is not)."""

TABULAR_KEY = 4_000_001
"""Splits the tabular learner's random streams from the continuous learner's."""

CHUNK_SECONDS = 0.05
"""Episodes run in chunks that grow while they take less than this (see ``_episodes``)."""


@dataclass(frozen=True)
class QLearningConfig:
    """Q-learning hyperparameters (seed Section 4.3.1)."""

    episodes: int = 300_000
    """Training episodes in all (the seed: 300,000)."""
    eval_every: int = 100
    """Training episodes between two evaluations."""
    eval_episodes: int = 10
    """Greedy episodes per evaluation; their mean return is a point of the curve."""
    learning_rate: tuple[float, float] = (0.95, 0.01)
    """Start and end of the linear learning-rate schedule (from scratch)."""
    epsilon: tuple[float, float] = (0.95, 0.01)
    """Start and end of the linear ε-greedy schedule (from scratch)."""
    transfer_learning_rate: tuple[float, float] = (0.5, 0.01)
    """The learning-rate schedule after a transfer."""
    transfer_epsilon: tuple[float, float] = (0.25, 0.01)
    """The ε schedule after a transfer."""
    gamma: float = 0.99
    """Discount factor (the seed does not state one)."""

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.eval_every < 1 or self.eval_episodes < 1:
            raise ValueError("episodes, eval_every and eval_episodes must be positive")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError("gamma must be in [0, 1]")
        for name in ("learning_rate", "epsilon", "transfer_learning_rate", "transfer_epsilon"):
            start, end = getattr(self, name)
            if not (0.0 <= end <= 1.0 and 0.0 <= start <= 1.0):
                raise ValueError(f"{name} must stay in [0, 1]")

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> QLearningConfig:
        """Inverse of :meth:`to_dict` (lists become tuples; unknown keys are an error)."""
        known = {f.name for f in dataclasses.fields(cls)}
        if unknown := set(values) - known:
            raise ValueError(f"unknown Q-learning settings: {', '.join(sorted(unknown))}")
        converted: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in values.items()
        }
        return cls(**converted)


def linear_schedule(start: float, end: float, episodes: int) -> np.ndarray:
    """``episodes`` values falling linearly from ``start`` (first) to ``end`` (last)."""
    return np.linspace(start, end, episodes) if episodes > 1 else np.full(episodes, start)


@dataclass(frozen=True)
class CurvePoint:
    """One evaluation: greedy returns of every seed after ``episode`` training episodes."""

    episode: int
    returns: np.ndarray
    """Mean greedy return per seed, ``(n_seeds,)``."""


@dataclass
class QLearner:
    """Q tables of several seeds on one task, trained phase by phase.

    Build it with :func:`make_learner`. ``train`` runs episodes with given schedules and
    evaluates every ``eval_every`` episodes; ``q`` may be overwritten between phases (a
    transfer). ``curve`` holds every evaluation so far, the first before any training.
    """

    task: TaskSpec
    seeds: tuple[int, ...]
    config: QLearningConfig
    q: np.ndarray
    """``(n_seeds, n_states, n_actions)``."""
    model: TabularModel | None
    """The compiled kernels' model of the task (``None``: the plain Gymnasium loop)."""
    train_rng: np.ndarray
    """SplitMix64 state of each seed's training stream (``uint64``, advanced in place)."""
    eval_rng: np.ndarray
    """SplitMix64 state of each seed's evaluation stream."""
    episodes_done: int = 0
    env_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """Training env steps per seed."""
    curve: list[CurvePoint] = field(default_factory=list)
    train_returns: list[np.ndarray] = field(default_factory=list)
    """Blocks of training-episode returns, ``(n_seeds, block)`` each."""
    _envs: list[tuple[gym.Env[Any, Any], gym.Env[Any, Any]]] = field(default_factory=list)

    @property
    def n_states(self) -> int:
        """Size of the state space."""
        return int(self.q.shape[1])

    @property
    def n_actions(self) -> int:
        """Size of the action space."""
        return int(self.q.shape[2])

    def evaluate(self, should_stop: StopCheck | None = None) -> CurvePoint:
        """``eval_episodes`` greedy episodes per seed (no learning); appended to ``curve``.

        Raises:
            StoppedError: ``should_stop`` (asked between episodes, at most every
                ``POLL_SECONDS``) said so; nothing is appended.
        """
        means = np.empty(len(self.seeds))
        returns = np.empty(self.config.eval_episodes)
        none = np.zeros(self.config.eval_episodes)
        poller = StopPoller(should_stop)
        for i in range(len(self.seeds)):
            if not self._episodes(i, none, none, learn=False, returns=returns, poller=poller):
                raise StoppedError("the evaluation was stopped")
            means[i] = returns.mean()
        point = CurvePoint(self.episodes_done, means)
        self.curve.append(point)
        return point

    def train(
        self,
        learning_rates: np.ndarray,
        epsilons: np.ndarray,
        on_eval: Callable[[CurvePoint], None] | None = None,
        should_stop: Callable[[], bool] | None = None,
    ) -> bool:
        """Train ``len(learning_rates)`` episodes per seed; ``False`` if stopped early.

        Evaluates first if nothing has been evaluated yet, then after every ``eval_every``
        episodes counted over the learner's life, and at the end of the phase.
        ``should_stop`` is asked after every such block and, inside blocks and
        evaluations, between episodes at most every ``POLL_SECONDS``. A run stopped inside
        a block leaves its tables part-way through it (use the learner no further).
        """
        if len(learning_rates) != len(epsilons):
            raise ValueError("one learning rate and one ε per episode")
        poller = StopPoller(should_stop)
        if not self.curve and not self._report(on_eval, poller):
            return False
        done, total = 0, len(learning_rates)
        while done < total:
            until_eval = self.config.eval_every - self.episodes_done % self.config.eval_every
            block = min(until_eval, total - done)
            returns = np.empty((len(self.seeds), block))
            for i in range(len(self.seeds)):
                lr, eps = learning_rates[done : done + block], epsilons[done : done + block]
                if not self._episodes(i, lr, eps, learn=True, returns=returns[i], poller=poller):
                    return False
            self.train_returns.append(returns)
            done += block
            self.episodes_done += block
            evaluating = self.episodes_done % self.config.eval_every == 0 or done == total
            if (evaluating and not self._report(on_eval, poller)) or poller.ask():
                return False
        return True

    def _report(self, on_eval: Callable[[CurvePoint], None] | None, poller: StopPoller) -> bool:
        """Evaluate and hand the point on; ``False`` if stopped during the evaluation."""
        try:
            point = self.evaluate(poller.ask if poller.active else None)
        except StoppedError:
            return False
        if on_eval is not None:
            on_eval(point)
        return True

    def _episodes(
        self,
        i: int,
        lr: np.ndarray,
        eps: np.ndarray,
        *,
        learn: bool,
        returns: np.ndarray,
        poller: StopPoller | None = None,
    ) -> bool:
        """Seed ``i``'s ``len(returns)`` episodes; ``False`` if ``poller`` stopped them.

        With a stop check they run in chunks of episodes, doubled while a chunk takes under
        ``CHUNK_SECONDS``, so that the check is asked between episodes: the kernels advance
        the tables and random streams in place, so the chunks give the same episodes.
        """
        if poller is None or not poller.active:
            self._run(i, lr, eps, learn, returns, None)
            return True
        done, size = 0, 1
        while done < len(returns):
            if poller.poll():
                return False
            end = min(done + size, len(returns))
            started = time.perf_counter()
            self._run(i, lr[done:end], eps[done:end], learn, returns[done:end], poller)
            if poller.stopped:  # inside a generic episode
                return False
            if time.perf_counter() - started < CHUNK_SECONDS:
                size *= 2
            done = end
        return True

    def _run(
        self,
        i: int,
        lr: np.ndarray,
        eps: np.ndarray,
        learn: bool,
        returns: np.ndarray,
        poller: StopPoller | None,
    ) -> None:
        """Seed ``i``'s episodes in one call of the kernels (or of the generic loop)."""
        rng = self.train_rng[i : i + 1] if learn else self.eval_rng[i : i + 1]
        if self.model is not None:
            steps = run_compiled(
                *self.model.kernel_args(), self.q[i], rng, lr, eps, self.config.gamma,
                self.model.max_steps, learn, returns,
            )  # fmt: skip
        else:
            train_env, eval_env = self._envs[i]
            steps = _gym_episodes(
                train_env if learn else eval_env, self.q[i], rng, lr, eps, self.config.gamma,
                learn, returns, poller,
            )  # fmt: skip
        if learn:
            self.env_steps[i] += steps

    def training_returns(self) -> np.ndarray:
        """Every training episode's return, ``(n_seeds, episodes_done)``."""
        if not self.train_returns:
            return np.zeros((len(self.seeds), 0))
        return np.concatenate(self.train_returns, axis=1)

    def close(self) -> None:
        """Close the Gymnasium envs of the generic loop, if any."""
        for pair in self._envs:
            for env in pair:
                env.close()
        self._envs.clear()


def make_learner(
    task: TaskSpec,
    seeds: Sequence[int],
    config: QLearningConfig,
    q_init: np.ndarray | None = None,
) -> QLearner:
    """A learner whose tables start at zero (or at ``q_init``, ``(S, A)`` or per seed).

    Raises:
        ValueError: if the task is not discrete in both spaces, or ``q_init`` has the wrong
            shape.
    """
    if not seeds:
        raise ValueError("at least one seed")
    env = make_env(task)
    try:
        if not (
            isinstance(env.observation_space, gym.spaces.Discrete)
            and isinstance(env.action_space, gym.spaces.Discrete)
        ):
            raise ValueError(
                f"{task.env_id} is not discrete (observations {env.observation_space}, "
                f"actions {env.action_space}); give it a 'discretize' grid"
            )
        model = tabular_model(env)
        shape = (len(seeds), int(env.observation_space.n), int(env.action_space.n))
    finally:
        env.close()
    q = np.zeros(shape)
    if q_init is not None:
        q[:] = np.broadcast_to(np.asarray(q_init, dtype=np.float64), shape)
    streams = [
        (
            derive_seed(s, Stream.ACTION_NOISE, TABULAR_KEY),
            derive_seed(s, Stream.EVALUATION, TABULAR_KEY),
        )
        for s in seeds
    ]
    learner = QLearner(
        task=task,
        seeds=tuple(int(s) for s in seeds),
        config=config,
        q=q,
        model=model,
        train_rng=np.array([a for a, _ in streams], dtype=np.uint64),
        eval_rng=np.array([b for _, b in streams], dtype=np.uint64),
        env_steps=np.zeros(len(seeds), np.int64),
    )
    if model is None:
        for seed, (train_stream, eval_stream) in zip(seeds, streams, strict=True):
            train_env, eval_env = make_env(task, seed), make_env(task, seed)
            train_env.reset(seed=int(train_stream % 2**31))
            eval_env.reset(seed=int(eval_stream % 2**31))
            learner._envs.append((train_env, eval_env))
    return learner


def _gym_episodes(
    env: gym.Env[Any, Any],
    q: np.ndarray,
    rng: np.ndarray,
    learning_rates: np.ndarray,
    epsilons: np.ndarray,
    gamma: float,
    learn: bool,
    returns: np.ndarray,
    poller: StopPoller | None = None,
) -> int:
    """:func:`kernels.run_episodes`, stepping a Gymnasium env (any discrete task).

    ``poller`` is polled every step (a Python step is slow enough to make an episode long);
    when it says stop, the episode is abandoned where it is.
    """
    total = 0
    limit = env.spec.max_episode_steps if env.spec is not None else None
    for e in range(len(returns)):
        s, _ = env.reset()
        episode_return = 0.0
        for _ in range(episode_cap(limit)):
            if poller is not None and poller.poll():
                return total
            a = kernels.choose(q, int(s), float(epsilons[e]), rng)
            s2, r, terminated, truncated, _ = env.step(a)
            episode_return += float(r)
            total += 1
            if learn:
                target = float(r) + (0.0 if terminated else gamma * float(q[int(s2)].max()))
                q[int(s), a] += learning_rates[e] * (target - q[int(s), a])
            s = s2
            if terminated or truncated:
                break
        returns[e] = episode_return
    return total


@dataclass(frozen=True)
class QLearningResult:
    """What a from-scratch run returns."""

    q: np.ndarray
    """Final tables, ``(n_seeds, S, A)``."""
    episodes: np.ndarray
    """Training episodes at each evaluation."""
    curve: np.ndarray
    """Mean greedy return per seed at each evaluation, ``(n_seeds, n_evals)``."""
    env_steps: np.ndarray
    """Training env steps per seed."""
    completed: bool
    """``False`` if ``should_stop`` ended the run early."""


def curve_of(learner: QLearner) -> tuple[np.ndarray, np.ndarray]:
    """``(episodes, returns (n_seeds, n_evals))`` of a learner's evaluations."""
    episodes = np.array([p.episode for p in learner.curve], dtype=np.int64)
    returns = np.stack([p.returns for p in learner.curve], axis=1)
    return episodes, returns


def learn_from_scratch(
    task: TaskSpec,
    seeds: Sequence[int],
    config: QLearningConfig | None = None,
    on_eval: Callable[[CurvePoint], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> QLearningResult:
    """Q-learning from zero tables with the scratch schedules, every seed."""
    config = config or QLearningConfig()
    learner = make_learner(task, seeds, config)
    try:
        completed = learner.train(
            linear_schedule(*config.learning_rate, config.episodes),
            linear_schedule(*config.epsilon, config.episodes),
            on_eval,
            should_stop,
        )
        episodes, curve = curve_of(learner)
        return QLearningResult(learner.q, episodes, curve, learner.env_steps.copy(), completed)
    finally:
        learner.close()
