"""Soft Actor-Critic for S stacked seeds: networks, optimisers and one gradient update.

The update reads top to bottom as in Haarnoja et al. (2018b, "SAC: Algorithms and
Applications"), with Stable-Baselines3's order of operations: temperature, critics, actor,
target critics. Batched seeds are independent problems: each loss is a *sum over seeds* of the
per-seed mean, so every seed receives exactly the gradient it would receive alone, and Adam
acts element-wise. Bit for bit, a seed's run is also the one it has in a stack of another size
only where Adam's kernel is given the same slices (``FusedAdam``'s ``groups``): an agent of
``groups`` equal groups of seeds trains each group exactly as an agent of that group alone.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, NamedTuple

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from workers.core.nn.mlp import (
    MLPParams,
    init_member,
    mlp_forward,
    mlp_forward_numpy,
    numpy_views,
    stack_members,
)
from workers.core.nn.optim import FusedAdam
from workers.core.sac.buffer import ReplayBatch
from workers.core.sac.config import SACConfig
from workers.core.sac.distributions import squashed_gaussian
from workers.core.sac.guidance import GuidanceBatch, behaviour_cloning_term
from workers.core.sac.randomness import UpdateDraws
from workers.core.seeding import Stream, torch_generator


class UpdateStats(NamedTuple):
    """Losses of one update, per seed, as tensors (no ``.item()`` in the hot loop)."""

    critic_loss: Tensor
    actor_loss: Tensor
    alpha: Tensor


def polyak_update(online: Sequence[Tensor], target: Sequence[Tensor], tau: float) -> None:
    """``target ← (1 - τ) target + τ online``, in place, in one fused call."""
    with torch.no_grad():
        torch._foreach_lerp_(list(target), list(online), tau)


def soft_bellman_target(
    rewards: Tensor,
    terminated: Tensor,
    next_q: Tensor,
    next_log_prob: Tensor,
    alpha: Tensor,
    gamma: float,
) -> Tensor:
    """``y = r + γ (1 - terminated) (min_j Q̄_j(s', a') - α log π(a'|s'))``.

    Only *termination* stops the bootstrap: a truncated episode (time limit) still
    bootstraps from ``s'``, since the state itself was not terminal.

    Args:
        rewards: ``r``, ``(S, B)``.
        terminated: 1.0 where ``s'`` is terminal, ``(S, B)``.
        next_q: ``min_j Q̄_j(s', a')`` from the target critics, ``(S, B)``.
        next_log_prob: ``log π(a'|s')``, ``(S, B)``.
        alpha: Temperatures, ``(S,)``.
        gamma: Discount factor.
    """
    soft_value = next_q - alpha.unsqueeze(-1) * next_log_prob
    return rewards + gamma * (1.0 - terminated) * soft_value


def critic_values(params: Sequence[Tensor], obs: Tensor, actions: Tensor) -> Tensor:
    """Both critics of every seed: ``(S, B, ·) -> (S, 2, B)``.

    Critic parameters are stacked as ``2S`` members, seed-major (seed i's twins at 2i, 2i+1).
    """
    x = torch.cat([obs, actions], dim=-1)
    n_seeds, batch, width = x.shape
    x = x.unsqueeze(1).expand(n_seeds, 2, batch, width).reshape(2 * n_seeds, batch, width)
    return mlp_forward(params, x).view(n_seeds, 2, batch)


class SACAgent:
    """Actor, twin critics, target critics and temperature of S seeds, stacked.

    Args:
        obs_dim: Observation size.
        act_dim: Action size (actions live in [-1, 1]; the trainer rescales them).
        seeds: One seed per stacked agent; seed i's networks come from ``torch.Generator``
            from its ``NETWORK_INIT`` stream (actor first, then its two critics).
        config: Hyperparameters.
        groups: Split the seeds into this many equal groups, consecutive in ``seeds``, each
            trained bit for bit as an agent of only that group would train it (e.g. two runs
            of three seeds in one agent); 1: one stack.

    Raises:
        ValueError: the seeds do not split into ``groups`` equal groups.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        seeds: Sequence[int],
        config: SACConfig,
        groups: int = 1,
    ) -> None:
        if groups < 1 or len(seeds) % groups:
            raise ValueError(f"{len(seeds)} seeds do not split into {groups} equal groups")
        self.obs_dim, self.act_dim, self._config = obs_dim, act_dim, config
        self.n_seeds, self.groups = len(seeds), groups
        hidden = list(config.hidden_sizes)
        actor_members: list[MLPParams] = []
        critic_members: list[MLPParams] = []
        for seed in seeds:
            generator = torch_generator(seed, Stream.NETWORK_INIT)
            actor_members.append(init_member([obs_dim, *hidden, 2 * act_dim], generator))
            for _ in range(2):
                critic_members.append(init_member([obs_dim + act_dim, *hidden, 1], generator))
        self.actor = stack_members(actor_members)
        self.critic = stack_members(critic_members)
        self.critic_target = [p.detach().clone() for p in self.critic]
        # Aliases of the critics' storage without autograd: the actor loss differentiates
        # through the critics with respect to actions only.
        self._critic_fixed = [p.detach() for p in self.critic]
        self.log_alpha = torch.full((self.n_seeds,), float(np.log(config.init_alpha)))
        self.log_alpha.requires_grad_(False)
        self.target_entropy = (
            -float(act_dim) if config.target_entropy is None else config.target_entropy
        )
        self.actor_optimizer = FusedAdam(self.actor, config.actor_lr, groups=groups)
        self.critic_optimizer = FusedAdam(self.critic, config.critic_lr, groups=groups)
        self.alpha_optimizer = FusedAdam([self.log_alpha], config.alpha_lr, groups=groups)
        self._actor_numpy = numpy_views(self.actor)

    @property
    def config(self) -> SACConfig:
        """The hyperparameters the networks and optimisers were built with (read-only)."""
        return self._config

    # ----------------------------------------------------------------------------- policy
    def _policy_head(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        out = mlp_forward(self.actor, obs)
        mean, log_std = out[..., : self.act_dim], out[..., self.act_dim :]
        return mean, log_std.clamp(self.config.log_std_min, self.config.log_std_max)

    def act(
        self, obs: NDArray[np.float32], noise: NDArray[np.float64] | None = None
    ) -> NDArray[np.float32]:
        """Actions in [-1, 1] for observations ``(S, n, obs_dim)``, computed in numpy.

        Args:
            obs: One row of observations per seed.
            noise: Standard normal ``(S, n, act_dim)`` to sample ``tanh(μ + σ ε)``; ``None``
                gives the deterministic action ``tanh(μ)`` (evaluation).
        """
        out = mlp_forward_numpy(self._actor_numpy, obs)
        mean = out[..., : self.act_dim]
        if noise is None:
            return np.tanh(mean)
        log_std = np.clip(
            out[..., self.act_dim :], self.config.log_std_min, self.config.log_std_max
        )
        return np.tanh(mean + np.exp(log_std) * noise).astype(np.float32)

    @torch.no_grad()
    def policy_values(self, seed_index: int, obs: Tensor, noise: Tensor) -> Tensor:
        """``E_{a~π}[min_j Q_j(s, a)]`` of one seed, over the given policy samples.

        Args:
            seed_index: Which stacked seed.
            obs: ``(n, obs_dim)``.
            noise: Standard normal ``(n, K, act_dim)``: K samples ``tanh(μ + σ ε)`` per state.

        Returns:
            ``(n,)``: the mean over the K samples of the smaller twin critic (no entropy term).
        """
        n, k, _ = noise.shape
        actor = [p[seed_index : seed_index + 1] for p in self.actor]
        out = mlp_forward(actor, obs.unsqueeze(0))[0]
        mean, log_std = out[..., : self.act_dim], out[..., self.act_dim :]
        log_std = log_std.clamp(self.config.log_std_min, self.config.log_std_max)
        actions = torch.tanh(mean.unsqueeze(1) + log_std.exp().unsqueeze(1) * noise)
        critics = [p[2 * seed_index : 2 * seed_index + 2] for p in self.critic]
        repeated = obs.unsqueeze(1).expand(n, k, obs.shape[-1]).reshape(1, n * k, -1)
        q = critic_values(critics, repeated, actions.reshape(1, n * k, -1)).amin(dim=1)
        return q.view(n, k).mean(-1)

    # ----------------------------------------------------------------------------- update
    def update(
        self,
        batch: ReplayBatch,
        draws: UpdateDraws,
        guidance: GuidanceBatch | None = None,
        train_actor: bool = True,
    ) -> UpdateStats:
        """One SAC gradient step for every seed on its own batch.

        Args:
            batch: Each seed's replay rows.
            draws: Each seed's policy noise.
            guidance: A teacher's pull on the actor (:mod:`workers.core.sac.guidance`): its
                behaviour-cloning term joins the actor loss.
            train_actor: ``False`` updates the critics alone (a critic warm-up: the actor and
                the temperature stay as they are, and the critics learn their values).
        """
        config = self.config
        alpha = self.log_alpha.detach().exp()  # this step's α, fixed before its own update

        # Reparameterised policy sample at s; its graph is reused by the actor loss below.
        mean, log_std = self._policy_head(batch.obs)
        pi = squashed_gaussian(mean, log_std, draws.noise[:, 0], draws.half_noise_sq[:, 0])

        # Temperature: J(α) = E[-log α · (log π(a|s) + H̄)] (Haarnoja et al. 2018b, Eq. 18,
        # in log α as SB3); its gradient is a batch mean, written directly.
        if train_actor:
            alpha_grad = -(pi.log_prob.detach() + self.target_entropy).mean(dim=-1)
            self.alpha_optimizer.step([alpha_grad])

        # Critics: regress both Q_j(s, a) on the soft Bellman target (2018b, Eq. 5).
        with torch.no_grad():
            next_mean, next_log_std = self._policy_head(batch.next_obs)
            nxt = squashed_gaussian(
                next_mean, next_log_std, draws.noise[:, 1], draws.half_noise_sq[:, 1]
            )
            next_q = critic_values(self.critic_target, batch.next_obs, nxt.action).amin(dim=1)
            target = soft_bellman_target(
                batch.rewards, batch.terminated, next_q, nxt.log_prob, alpha, config.gamma
            )
        q = critic_values(self.critic, batch.obs, batch.actions)
        # Σ_seeds ½ Σ_j MSE(Q_j, y): SB3's critic loss, per seed.
        critic_loss = 0.5 * (q - target.unsqueeze(1)).square().mean(dim=-1).sum(dim=1)
        self.critic_optimizer.step(torch.autograd.grad(critic_loss.sum(), self.critic))

        if not train_actor:
            polyak_update(self.critic, self.critic_target, config.tau)
            return UpdateStats(critic_loss.detach(), torch.zeros_like(alpha), alpha)

        # Actor (Eq. 7): minimise E[α log π(a|s) - min_j Q_j(s, a)] through the updated critics.
        q_pi = critic_values(self._critic_fixed, batch.obs, pi.action).amin(dim=1)
        actor_loss = (alpha.unsqueeze(-1) * pi.log_prob - q_pi).mean(dim=-1)
        if guidance is not None:  # Kickstarting's annealed pull toward the teacher
            actor_loss = actor_loss + behaviour_cloning_term(mean, q_pi, guidance)
        self.actor_optimizer.step(torch.autograd.grad(actor_loss.sum(), self.actor))

        polyak_update(self.critic, self.critic_target, config.tau)
        return UpdateStats(critic_loss.detach(), actor_loss.detach(), alpha)

    # ----------------------------------------------------------------------------- members
    def load_member(
        self,
        index: int,
        actor: Sequence[Tensor] | None = None,
        critic: Sequence[Tensor] | None = None,
        critic_target: Sequence[Tensor] | None = None,
        log_alpha: float | None = None,
    ) -> None:
        """Overwrite seed ``index``'s networks in place (a warm start); ``None`` keeps a part.

        Args:
            index: The stacked seed.
            actor: One actor, ``[W0 (in, out), b0 (1, out), ...]``.
            critic: Its twin critics, ``[W0 (2, in, out), b0 (2, 1, out), ...]``.
            critic_target: Their target networks, shaped as ``critic`` (default: ``critic``).
            log_alpha: Its log-temperature.

        The optimisers' moments are kept: they scale the next steps, and starting them from
        zero under a step count in the thousands would make the first steps ~3× ``lr``.
        """
        with torch.no_grad():
            if actor is not None:
                for mine, theirs in zip(self.actor, actor, strict=True):
                    mine[index].copy_(theirs)
            if critic is not None:
                rows = slice(2 * index, 2 * index + 2)
                targets = critic if critic_target is None else critic_target
                for mine, mine_target, theirs, theirs_target in zip(
                    self.critic, self.critic_target, critic, targets, strict=True
                ):
                    mine[rows].copy_(theirs)
                    mine_target[rows].copy_(theirs_target)
            if log_alpha is not None:
                self.log_alpha[index] = log_alpha

    def member(self, index: int) -> dict[str, Any]:
        """Seed ``index``'s networks and temperature (detached copies): what an entry keeps."""
        rows = slice(2 * index, 2 * index + 2)
        return {
            "actor": [p[index].detach().clone() for p in self.actor],
            "critic": [p[rows].detach().clone() for p in self.critic],
            "critic_target": [p[rows].clone() for p in self.critic_target],
            "log_alpha": float(self.log_alpha[index]),
        }

    def _member_views(self, index: int) -> list[Tensor]:
        """Every tensor slice that belongs to seed ``index``: networks and Adam moments."""
        critic_rows = slice(2 * index, 2 * index + 2)
        views = [p[index] for p in self.actor] + [p[critic_rows] for p in self.critic]
        views += [p[critic_rows] for p in self.critic_target] + [self.log_alpha[index]]
        for optimizer, rows in (
            (self.actor_optimizer, index),
            (self.critic_optimizer, critic_rows),
            (self.alpha_optimizer, index),
        ):
            views += [m[rows] for m in optimizer.exp_avgs + optimizer.exp_avg_sqs]
        return views

    @contextmanager
    def only_members(self, changing: Sequence[bool]) -> Iterator[None]:
        """Within the block, only seeds whose ``changing`` is true may change.

        The others' networks, temperatures and Adam moments are restored on exit, so updates
        aimed at some seeds (a warm start's critic warm-up, its behaviour cloning) leave the
        rest exactly as they were. Adam's step count is shared by every seed and keeps the
        block's steps.
        """
        if len(changing) != self.n_seeds:
            raise ValueError(f"{len(changing)} flags for {self.n_seeds} seeds")
        kept = {i: [v.detach().clone() for v in self._member_views(i)]
                for i, flag in enumerate(changing) if not flag}  # fmt: skip
        try:
            yield
        finally:
            with torch.no_grad():
                for i, saved in kept.items():
                    for view, value in zip(self._member_views(i), saved, strict=True):
                        view.copy_(value)

    # ----------------------------------------------------------------------------- state
    def state_dict(self) -> dict[str, Any]:
        """Everything the agent learned: networks, target networks, α and optimiser states."""
        return {
            "actor": [p.detach().clone() for p in self.actor],
            "critic": [p.detach().clone() for p in self.critic],
            "critic_target": [p.clone() for p in self.critic_target],
            "log_alpha": self.log_alpha.detach().clone(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "alpha_optimizer": self.alpha_optimizer.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore in place (numpy views and aliases of the parameters stay valid)."""
        with torch.no_grad():
            for mine, saved in (
                (self.actor, state["actor"]),
                (self.critic, state["critic"]),
                (self.critic_target, state["critic_target"]),
            ):
                for p, s in zip(mine, saved, strict=True):
                    p.copy_(s)
            self.log_alpha.copy_(state["log_alpha"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        self.alpha_optimizer.load_state_dict(state["alpha_optimizer"])
