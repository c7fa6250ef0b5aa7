"""The SAC training loop for S seeds in lockstep, with SimKnoT's hooks.

Per env step every seed acts in its own env, stores the transition in its own buffer, and,
once warm-up is over, all seeds take one stacked gradient update. On top of plain SAC:

* ``train(..., behaviour=fn)``: act with any callable (the transferred source policy) while
  every transition still lands in the buffer and the agent keeps updating (Algorithm 2);
* ``optimize_fixed_buffer(E)``: E updates on the current buffer, no new data (Algorithm 1,
  lines 13-15);
* ``dataset(i)``: seed i's whole replay data as a :class:`~workers.core.dataset.Dataset`;
* ``save_checkpoint`` / ``load_checkpoint``: resume exactly where a run stopped.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from numpy.typing import NDArray

from workers.core.dataset import Dataset
from workers.core.envs import TaskSpec, describe_env, make_env
from workers.core.envs.factory import EnvInfo
from workers.core.sac.agent import SACAgent
from workers.core.sac.buffer import BatchedReplayBuffer
from workers.core.sac.checkpoint import read_checkpoint, write_checkpoint
from workers.core.sac.config import SACConfig
from workers.core.sac.curve import LearningCurve
from workers.core.sac.episodes import record_step
from workers.core.sac.evaluation import LockstepEvaluation, evaluate_if_due
from workers.core.sac.events import (
    BehaviourPolicy,
    Callback,
    EpisodeEvent,
    EvaluationEvent,
    ProgressEvent,
    SharedActing,
)
from workers.core.sac.guidance import GuidanceStore, Teacher
from workers.core.sac.policy import GaussianPolicy, PolicyConfig
from workers.core.sac.randomness import UpdateRandomness
from workers.core.sac.source_agent import SourceAgent
from workers.core.seeding import Stream, numpy_generator, torch_generator
from workers.core.stopping import StopCheck, StopPoller

PROGRESS_EVERY = 250
"""Env steps (or updates) between progress events (``should_stop`` is asked at each, and at
most ``POLL_SECONDS`` apart in between: :mod:`workers.core.stopping`)."""


VALUE_ACTION_SAMPLES = 10
"""Policy samples per state in :meth:`SACTrainer.policy_values`."""
VALUE_ROWS_PER_CHUNK = 4096


class UnsupportedTaskError(ValueError):
    """The task's spaces are not the flat continuous boxes SAC needs."""


@dataclass(frozen=True)
class SegmentResult:
    """What one call of :meth:`SACTrainer.train` did."""

    steps: int
    """Env steps taken per seed."""
    updates: int
    """Gradient updates taken (each serves all seeds)."""
    seconds: float
    stopped: bool
    """Whether ``should_stop`` ended the segment early."""

    @property
    def steps_per_second(self) -> float:
        """Env steps per second per seed."""
        return self.steps / self.seconds if self.seconds > 0 else 0.0


class ActionScaler:
    """Maps the policy's [-1, 1] to the env's ``[low, high]`` and back."""

    def __init__(self, low: NDArray[np.floating], high: NDArray[np.floating]) -> None:
        self.low: NDArray[np.float32] = np.asarray(low, dtype=np.float32)
        self.high: NDArray[np.float32] = np.asarray(high, dtype=np.float32)
        self.half_range: NDArray[np.float32] = (0.5 * (self.high - self.low)).astype(np.float32)

    def to_env(self, unit: NDArray[np.floating]) -> NDArray[np.float32]:
        """[-1, 1] to env units."""
        return (self.low + (np.asarray(unit, np.float32) + 1.0) * self.half_range).astype(
            np.float32
        )

    def to_unit(self, action: NDArray[np.floating]) -> NDArray[np.float32]:
        """Env units (clipped to the bounds) to [-1, 1]."""
        clipped = np.clip(np.asarray(action, np.float32), self.low, self.high)
        return ((clipped - self.low) / self.half_range - 1.0).astype(np.float32)


def check_continuous(info: EnvInfo, env_id: str, learner: str = "SAC") -> None:
    """Refuse a task whose spaces are not flat, bounded continuous boxes.

    Raises:
        UnsupportedTaskError: It names the space and what ``learner`` needs.
    """
    for name, space in (("observation", info.observation), ("action", info.action)):
        if not space.is_continuous:
            raise UnsupportedTaskError(
                f"{env_id}: {learner} needs a flat continuous (Box) {name} space, "
                f"got {space.kind} {list(space.shape)}"
            )
    assert info.action.low is not None and info.action.high is not None
    if not (np.isfinite(info.action.low).all() and np.isfinite(info.action.high).all()):
        raise UnsupportedTaskError(f"{env_id}: {learner} needs a bounded action space")


class SACTrainer:
    """SAC on one task for S seeds, stacked in one process.

    Args:
        task: The environment.
        seeds: One independent run per seed; seed ``k`` seeds its env (first reset) and
            action space (warm-up samples), and through :mod:`workers.core.seeding` its
            networks, update noise, action noise and evaluation resets.
        config: Hyperparameters (Table A.3 by default), fixed for the trainer's life.
        groups: Train the seeds as this many equal groups, each bit for bit as a trainer of
            only that group's seeds would (``SACAgent``'s ``groups``); 1: one stack.
    """

    def __init__(
        self,
        task: TaskSpec,
        seeds: Sequence[int],
        config: SACConfig | None = None,
        groups: int = 1,
    ) -> None:
        if not seeds:
            raise ValueError("at least one seed is needed")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must be distinct, got {list(seeds)}")
        self.task, self.seeds = task, [int(s) for s in seeds]
        cfg = config or SACConfig()
        self.envs = [make_env(task, seed) for seed in self.seeds]
        self.env_info = describe_env(self.envs[0])
        check_continuous(self.env_info, task.env_id)
        self.obs_dim = self.env_info.observation.dim
        self.act_dim = self.env_info.action.dim
        space = self.envs[0].action_space
        assert isinstance(space, gym.spaces.Box)
        self.scaler = ActionScaler(space.low, space.high)

        n = len(self.seeds)
        self.agent = SACAgent(self.obs_dim, self.act_dim, self.seeds, cfg, groups)
        self.buffer = BatchedReplayBuffer(n, cfg.buffer_size, self.obs_dim, self.act_dim)
        self.update_randomness = UpdateRandomness(
            self.seeds, cfg.batch_size, self.act_dim, cfg.rng_pool_updates
        )
        self.action_rngs = [numpy_generator(s, Stream.ACTION_NOISE) for s in self.seeds]
        self.obs = np.stack(
            [env.reset(seed=seed)[0] for env, seed in zip(self.envs, self.seeds, strict=True)]
        ).astype(np.float32)
        self.episode_returns = np.zeros(n)
        self.episode_lengths = np.zeros(n, dtype=np.int64)
        self.num_steps = 0
        self.num_updates = 0
        self.num_evaluations = 0
        self.curve = LearningCurve()
        self.episodes: list[list[tuple[int, float, int]]] = [[] for _ in self.seeds]
        """Per seed: (env step at the end, return, length) of every training episode."""
        self.evaluation = LockstepEvaluation(task, self.seeds, cfg.eval_episodes)
        self.guidance: GuidanceStore | None = None
        """A teacher's annealed pull on the actor (:meth:`guide_actor`), while it lasts."""

    @property
    def config(self) -> SACConfig:
        """The hyperparameters, fixed at construction: the agent's own, so the two never differ.

        For other settings build a new trainer (``SACTrainer(task, seeds, replace(config, ...))``).
        """
        return self.agent.config

    @property
    def n_seeds(self) -> int:
        """Number of stacked seeds."""
        return len(self.seeds)

    # ------------------------------------------------------------------------- env loop
    def _choose_actions(
        self, behaviour: BehaviourPolicy | SharedActing | None
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(env-unit actions, [-1, 1] actions) of every seed for the current observations."""
        if isinstance(behaviour, SharedActing):
            guide, acting = behaviour.act_some(self.obs, self.episode_lengths)
            own_env, own_unit = self._choose_actions(None)
            if not acting.any():
                return own_env, own_unit
            guide_unit = self.scaler.to_unit(np.asarray(guide, dtype=np.float32))
            unit = np.where(acting[:, None], guide_unit, own_unit).astype(np.float32)
            return np.where(acting[:, None], self.scaler.to_env(unit), own_env), unit
        if behaviour is not None:
            env_actions = np.asarray(behaviour(self.obs), dtype=np.float32)
            if env_actions.shape != (self.n_seeds, self.act_dim):
                raise ValueError(
                    f"behaviour policy returned shape {env_actions.shape}, "
                    f"expected {(self.n_seeds, self.act_dim)}"
                )
            unit = self.scaler.to_unit(env_actions)
            return self.scaler.to_env(unit), unit
        if self.num_steps < self.config.learning_starts:
            env_actions = np.stack([env.action_space.sample() for env in self.envs])
            unit = self.scaler.to_unit(env_actions)
            return env_actions.astype(np.float32), unit
        noise = np.stack([rng.standard_normal(self.act_dim) for rng in self.action_rngs])
        unit = self.agent.act(self.obs[:, None], noise[:, None])[:, 0]
        return self.scaler.to_env(unit), unit

    def _env_step(
        self, behaviour: BehaviourPolicy | SharedActing | None, callback: Callback | None
    ) -> None:
        if self.guidance is not None:  # the teacher's action at the state about to be stored
            self.guidance.fill(self.obs[:, None], np.array([self.buffer.ptr]))
        env_actions, unit = self._choose_actions(behaviour)
        n = self.n_seeds
        next_obs = np.empty((n, self.obs_dim), dtype=np.float32)
        rewards = np.empty(n, dtype=np.float32)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        for i, env in enumerate(self.envs):
            o, r, term, trunc, _ = env.step(env_actions[i])
            next_obs[i], rewards[i], terminated[i], truncated[i] = o, r, term, trunc
        self.buffer.add(self.obs, unit, rewards, next_obs, terminated, truncated)
        self.num_steps += 1
        self.obs = next_obs
        record_step(self, rewards, terminated | truncated, callback)

    def _update(self, train_actor: bool = True) -> None:
        draws = self.update_randomness.draw(self.buffer.size)
        guidance = None
        if self.guidance is not None:
            if self.guidance.active(self.num_steps):
                guidance = self.guidance.batch(draws.indices, self.num_steps)
            else:
                self.guidance = None  # annealed away: the plain update from here on
        self.agent.update(self.buffer.sample(draws.indices), draws, guidance, train_actor)
        self.num_updates += 1

    # ------------------------------------------------------------------------- transfer hooks
    def guide_actor(self, teacher: Teacher, weights: Sequence[float], anneal_steps: int) -> None:
        """Pull the actor toward ``teacher`` from now on, ``λ`` falling to 0 in ``anneal_steps``.

        The teacher's actions are computed at once for every stored state and then for each
        new one (:mod:`workers.core.sac.guidance`); seeds whose weight is 0 feel no pull.
        """
        store = GuidanceStore(
            self.n_seeds, self.buffer.capacity, self.act_dim, teacher, np.asarray(weights),
            self.num_steps, anneal_steps,
        )  # fmt: skip
        size = self.buffer.size
        for start in range(0, size, VALUE_ROWS_PER_CHUNK):
            rows = slice(start, min(size, start + VALUE_ROWS_PER_CHUNK))
            store.fill(self.buffer.storage[:, rows, self.buffer.obs_cols], rows)
        self.guidance = store if store.active(self.num_steps) else None

    def warm_up_critics(
        self, updates: int, seeds: Sequence[bool], should_stop: StopCheck | None = None
    ) -> SegmentResult:
        """``updates`` critic-only updates on the buffer (the actor and α frozen), no env step.

        Only the seeds flagged in ``seeds`` change (``SACAgent.only_members``): a warm
        start fits its critics to the actor it was given before that actor moves.
        """
        start_time, start_updates = time.perf_counter(), self.num_updates
        poller, stopped = StopPoller(should_stop), False
        with self.agent.only_members(seeds):
            for _ in range(updates):
                self._update(train_actor=False)
                if poller.poll():
                    stopped = True
                    break
        return SegmentResult(
            0, self.num_updates - start_updates, time.perf_counter() - start_time, stopped
        )

    def end_episodes(self, callback: Callback | None = None) -> None:
        """End every seed's running episode now, as a time limit would, and reset its env.

        The last stored transition is marked truncated (it still bootstraps), and each
        episode that had begun is recorded with its return so far.
        """
        if self.buffer.size:
            self.buffer.storage[:, (self.buffer.ptr - 1) % self.buffer.capacity,
                                self.buffer.trunc_col] = 1.0  # fmt: skip
        for i, env in enumerate(self.envs):
            if self.episode_lengths[i] > 0:
                episode = (self.num_steps, float(self.episode_returns[i]),
                           int(self.episode_lengths[i]))  # fmt: skip
                self.episodes[i].append(episode)
                if callback is not None:
                    callback(EpisodeEvent(i, self.seeds[i], *episode))
            self.obs[i] = env.reset()[0]
            self.episode_returns[i], self.episode_lengths[i] = 0.0, 0

    def deterministic_behaviour(self) -> BehaviourPolicy:
        """The agent's own deterministic policy ``tanh(μ(s))`` in env units, as a behaviour."""

        def act(obs: NDArray[np.float32]) -> NDArray[np.float32]:
            return self.scaler.to_env(self.agent.act(np.asarray(obs, np.float32)[:, None])[:, 0])

        return act

    def _maybe_evaluate(self, callback: Callback | None, poller: StopPoller | None = None) -> bool:
        """Evaluate if one is due at this step; ``False`` if stopped during it.

        A stopped evaluation records nothing: its episodes did not end, so their returns are
        no point of the learning curve (the next segment evaluates this step again).
        """
        ask = None if poller is None else poller.ask
        return evaluate_if_due(
            self.curve, self.num_steps, self.config.eval_every,
            lambda: self.evaluate(should_stop=ask), callback,
        )  # fmt: skip

    def train(
        self,
        steps: int,
        *,
        behaviour: BehaviourPolicy | SharedActing | None = None,
        callback: Callback | None = None,
        should_stop: StopCheck | None = None,
        checkpoint_dir: str | Path | None = None,
        checkpoint_every: int = 0,
        phase: str = "training",
    ) -> SegmentResult:
        """Run ``steps`` env steps per seed (continuing the step count of earlier calls).

        Uniform random actions are used while fewer than ``learning_starts`` steps have been
        taken in total, unless ``behaviour`` is given: then it acts on every step of this
        segment. Evaluations happen at every multiple of ``eval_every`` (step 0 included).

        Args:
            steps: Env steps per seed to take.
            behaviour: Optional policy acting instead of the agent (Algorithm 2), or for
                some seeds at some steps (a :class:`SharedActing`, guided roll-in).
            callback: Receives evaluation, episode and progress events.
            should_stop: Asked every ``PROGRESS_EVERY`` steps, at most every
                ``POLL_SECONDS`` of work in between and inside evaluations (see
                :mod:`workers.core.stopping`); ``True`` ends the segment.
            checkpoint_dir: Where to save checkpoints, if anywhere.
            checkpoint_every: Save a checkpoint every this many env steps (0: never).
            phase: Name of this segment in progress events (``sampling``, ``transfer``...).
        """
        if steps < 0:
            raise ValueError(f"steps must be non-negative, not {steps}")
        start_time, start_steps, start_updates = (
            time.perf_counter(),
            self.num_steps,
            self.num_updates,
        )
        poller = StopPoller(should_stop)
        stopped = not self._maybe_evaluate(callback, poller)
        done = 0
        while not stopped and done < steps:
            done += 1
            stopped = not self._train_step(behaviour, callback, poller)
            if (
                checkpoint_dir is not None
                and checkpoint_every
                and self.num_steps % checkpoint_every == 0
            ):
                self.save_checkpoint(checkpoint_dir)
            if done % PROGRESS_EVERY == 0 or done == steps:
                if callback is not None:
                    callback(ProgressEvent(phase, done, steps))
                stopped = stopped or (done < steps and poller.ask())
            else:
                stopped = stopped or poller.poll()
        return SegmentResult(
            self.num_steps - start_steps,
            self.num_updates - start_updates,
            time.perf_counter() - start_time,
            stopped,
        )

    def _train_step(
        self,
        behaviour: BehaviourPolicy | SharedActing | None,
        callback: Callback | None,
        poller: StopPoller,
    ) -> bool:
        """One env step, its updates and any evaluation due; ``False`` if stopped."""
        self._env_step(behaviour, callback)
        if self.num_steps > self.config.learning_starts:
            for _ in range(self.config.updates_per_step):
                self._update()
        return self._maybe_evaluate(callback, poller)

    def optimize_fixed_buffer(
        self,
        updates: int,
        *,
        callback: Callback | None = None,
        should_stop: StopCheck | None = None,
    ) -> SegmentResult:
        """Fixed-buffer optimisation: ``updates`` updates on the buffer, no env step.

        No new data is added (Algorithm 1, lines 13-15; E = 4000 in the seed).
        ``should_stop`` is asked every ``PROGRESS_EVERY`` updates and at most every
        ``POLL_SECONDS`` in between.
        """
        if updates < 0:
            raise ValueError(f"updates must be non-negative, not {updates}")
        if updates and self.buffer.size == 0:
            raise ValueError("fixed-buffer optimisation needs a non-empty buffer")
        start_time, start_updates = time.perf_counter(), self.num_updates
        poller = StopPoller(should_stop)
        stopped = False
        for done in range(1, updates + 1):
            self._update()
            if done % PROGRESS_EVERY == 0 or done == updates:
                if callback is not None:
                    callback(ProgressEvent("fbo", done, updates))
                stopped = done < updates and poller.ask()
            else:
                stopped = poller.poll()
            if stopped:
                break
        return SegmentResult(
            0, self.num_updates - start_updates, time.perf_counter() - start_time, stopped
        )

    # ------------------------------------------------------------------------- evaluation
    def evaluate(self, should_stop: StopCheck | None = None) -> EvaluationEvent:
        """``eval_episodes`` deterministic episodes per seed, each in its own env.

        All S × E episodes run in lockstep (one actor pass per step). Episode e of
        evaluation k of seed s resets with a seed fixed by (s, k, e), so evaluations are
        reproducible and independent of the training envs.

        Args:
            should_stop: Asked at most every ``POLL_SECONDS`` inside the episodes, so an
                evaluation stops even when its episodes would never end (a huge time limit).

        Raises:
            StoppedError: ``should_stop`` said so before every episode ended (the evaluation
                counts for nothing: the next one reuses its reset seeds).
        """
        returns, lengths = self.evaluation.run(
            lambda obs: self.scaler.to_env(self.agent.act(obs)), self.num_evaluations,
            self.obs_dim, should_stop,
        )  # fmt: skip
        self.num_evaluations += 1
        return EvaluationEvent(self.num_steps, returns, lengths)

    # ------------------------------------------------------------------------- outputs
    def dataset(self, seed_index: int) -> Dataset:
        """Seed ``seed_index``'s whole replay data, oldest first, actions in env units."""
        rows = self.buffer.chronological(seed_index)
        b = self.buffer
        data = Dataset(
            obs=rows[:, b.obs_cols].copy(),
            actions=self.scaler.to_env(rows[:, b.act_cols]),
            rewards=rows[:, b.rew_col].copy(),
            next_obs=rows[:, b.next_obs_cols].copy(),
            terminated=rows[:, b.term_col] > 0.5,
            truncated=rows[:, b.trunc_col] > 0.5,
        )
        return data.with_bounds(self.env_info.observation, self.env_info.action)

    def policy(self, seed_index: int) -> GaussianPolicy:
        """Seed ``seed_index``'s actor as a standalone policy in env units."""
        config = PolicyConfig(
            obs_dim=self.obs_dim,
            act_dim=self.act_dim,
            hidden_sizes=tuple(self.config.hidden_sizes),
            action_low=tuple(float(v) for v in self.scaler.low),
            action_high=tuple(float(v) for v in self.scaler.high),
            log_std_min=self.config.log_std_min,
            log_std_max=self.config.log_std_max,
        )
        return GaussianPolicy.from_stacked(config, self.agent.actor, seed_index).eval()

    def source_agent(self, seed_index: int) -> SourceAgent:
        """Seed ``seed_index``'s twin Q critics and temperature (what an entry keeps)."""
        return SourceAgent.of_member(self.agent.member(seed_index), self.obs_dim, self.act_dim)

    def policy_values(self, seed_index: int, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """``E_{a~π}[min_j Q_j(s, a)]`` of seed ``seed_index`` for raw observations ``(n, d)``.

        The value of its policy under its twin critics (no entropy term), averaged over
        ``VALUE_ACTION_SAMPLES`` policy samples per state drawn from the seed's evaluation
        stream: what a knowledge-base entry's critic is distilled from.
        """
        generator = torch_generator(self.seeds[seed_index], Stream.EVALUATION)
        values = np.empty(len(obs), dtype=np.float32)
        for start in range(0, len(obs), VALUE_ROWS_PER_CHUNK):
            chunk = torch.as_tensor(
                np.asarray(obs[start : start + VALUE_ROWS_PER_CHUNK], np.float32)
            )
            noise = torch.randn(len(chunk), VALUE_ACTION_SAMPLES, self.act_dim, generator=generator)
            chunk_values = self.agent.policy_values(seed_index, chunk, noise)
            values[start : start + len(chunk)] = chunk_values.numpy()
        return values

    def close(self) -> None:
        """Close every env."""
        for env in self.envs:
            env.close()
        self.evaluation.close()

    # ------------------------------------------------------------------------- checkpoints
    def save_checkpoint(self, directory: str | Path) -> Path:
        """Save everything a resumed run needs; see :mod:`workers.core.sac.checkpoint`."""
        return write_checkpoint(self, Path(directory))

    @classmethod
    def load_checkpoint(cls, directory: str | Path) -> SACTrainer:
        """Rebuild a trainer from :meth:`save_checkpoint`'s folder, ready to continue."""
        checkpoint = read_checkpoint(Path(directory))
        trainer = cls(checkpoint.task, checkpoint.seeds, checkpoint.config, checkpoint.groups)
        checkpoint.restore(trainer)
        return trainer
