"""Transfer modes: how a chosen source gets into the target's learner (Algorithm 2's slot).

Algorithm 1 runs the same phases whatever the mode (sampling, similarity, the transfer
period, FBO, training); a mode only decides, per seed with a :class:`TransferPlan`, what the
transfer period does. Each is a small function of the trainer, the plans and the budget that
returns who acts during the period (:class:`TransferPeriod`); it may change the trainer first.

``seed``
    Algorithm 2 as written: the source policy acts, deterministically, through the maps for
    the whole period while the target SAC, from its own weights, learns from that data.
    Kept bit for bit for reproduction. Its flaw is measured in ``docs/results.md``: nothing of
    the source reaches the target's weights, and a learner that trains on data its own policy
    did not collect learns poorly from it (the "tandem" effect, Ostrovski et al. 2021).
``warm-start``
    The target's actor *becomes* the mapped source policy, and its critics value it, before
    the period; then the target acts itself (with its own exploration noise) and learns on:
    * the actor: an exact copy of the source actor's weights where the plan is the env-unit
      identity with equal action boxes (:attr:`TransferPlan.exact_identity`), else behaviour
      cloning of the guide ``π_src`` through the maps on the target's stored states;
    * the critics: the source's Q critics and temperature where the entry keeps them and the
      shapes match the target's (an exact identity), else ``critic_warmup`` critic-only
      updates on the buffer with the actor frozen, so they value the actor they were given;
    * while the period lasts, an annealed behaviour-cloning term toward the guide
      (Kickstarting, Schmitt et al. 2018; :mod:`workers.core.sac.guidance`) keeps the early
      actor from following a critic still learning the target.
``roll-in``
    Guided roll-in (JSRL, Uchendu et al. 2023): the guide acts the first ``h`` steps of each
    episode and the target's own actor the rest, ``h`` shrinking as the target's episodes
    reach the guide's return (:class:`RollIn`), and to 0 by the end of the period at the
    latest. The target learns from episodes that start where the guide leads them.

Seeds without a plan (the judge refused every candidate) act and learn as in plain SAC.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray

from workers.core.nn.optim import FusedAdam
from workers.core.sac import SACTrainer
from workers.core.sac.events import BehaviourPolicy, SharedActing
from workers.core.seeding import Stream, derive_seed
from workers.core.stopping import StopCheck
from workers.core.transfer.budget import TransferBudget
from workers.core.transfer.mapping import PerSeedBehaviour
from workers.core.transfer.mode_names import TRANSFER_MODES, TransferMode
from workers.core.transfer.plan import TransferPlan

Plans = Sequence[TransferPlan | None]
"""Per target seed: what it transfers (``None``: nothing)."""
GuideReturns = Sequence[float | None] | None
"""Per target seed: the return its kept candidate reached in the judge's window (``None``:
unjudged)."""


@dataclass(frozen=True)
class TransferPeriod:
    """What a mode set up for the transfer period."""

    behaviour: BehaviourPolicy | SharedActing | None
    """Who acts during the period (``None``: every seed's own actor)."""
    warm_start: list[dict[str, object] | None]
    """Per seed, how its learner was started (``None``: not warm-started)."""


# ------------------------------------------------------------------------------- seed
def seed_mode(
    trainer: SACTrainer,
    plans: Plans,
    budget: TransferBudget,
    stop: StopCheck,
    guide_returns: GuideReturns = None,
) -> TransferPeriod:
    """Algorithm 2: the guides act, the target learns from their data."""
    if all(plan is not None for plan in plans):
        guides = [plan.guide for plan in plans if plan is not None]
        return TransferPeriod(PerSeedBehaviour(guides), [None] * len(plans))
    return TransferPeriod(_GuidedSeeds(plans), [None] * len(plans))


class _GuidedSeeds:
    """The guides of the seeds that have one act; the others' own actors act."""

    def __init__(self, plans: Plans) -> None:
        self.plans = list(plans)
        self.acting = np.array([plan is not None for plan in plans])

    def act_some(
        self, obs: NDArray[np.float32], episode_steps: NDArray[np.int64]
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        actions = _guide_actions(self.plans, obs, self.acting)
        return actions, self.acting


def _guide_actions(
    plans: Plans, obs: NDArray[np.float32], rows: NDArray[np.bool_]
) -> NDArray[np.float32]:
    """The guides' env-unit actions for the seeds in ``rows`` (zeros elsewhere)."""
    act_dim = next(p.target_bounds.actions.low.shape[0] for p in plans if p is not None)
    actions = np.zeros((len(plans), act_dim), np.float32)
    for i, plan in enumerate(plans):
        if plan is not None and rows[i]:
            actions[i] = plan.guide(obs[i : i + 1])[0]
    return actions


# ------------------------------------------------------------------------------- warm start
def warm_start_mode(
    trainer: SACTrainer,
    plans: Plans,
    budget: TransferBudget,
    stop: StopCheck,
    guide_returns: GuideReturns = None,
) -> TransferPeriod:
    """Start each planned seed's learner as its mapped source; see the module docstring."""
    records: list[dict[str, object] | None] = []
    cloned, fitted = [False] * len(plans), [False] * len(plans)
    hidden = tuple(trainer.config.hidden_sizes)
    for i, plan in enumerate(plans):
        if plan is None:
            records.append(None)
            continue
        actor = plan.source_actor()
        copied = (
            plan.exact_identity and actor is not None and tuple(actor.config.hidden_sizes) == hidden
        )
        if copied:
            assert actor is not None
            trainer.agent.load_member(i, actor=_stacked_layers(actor))
        cloned[i] = not copied
        source = plan.source_agent() if copied else None
        critics = source is not None and source.fits(trainer.obs_dim, trainer.act_dim, hidden)
        if critics:
            assert source is not None
            trainer.agent.load_member(
                i, critic=source.critic, critic_target=source.critic_target,
                log_alpha=source.log_alpha,
            )  # fmt: skip
        fitted[i] = not critics
        records.append({
            "actor": "copied" if copied else "cloned",
            "critics": "source" if critics else "warm-up",
        })  # fmt: skip
    teacher = _teacher(trainer, plans)
    if any(cloned):
        clone_actor(trainer, teacher, cloned, budget.bc_updates, stop)
    if any(fitted) and budget.critic_warmup:
        trainer.warm_up_critics(budget.critic_warmup, fitted, stop)
    weights = [budget.bc_weight if plan is not None else 0.0 for plan in plans]
    trainer.guide_actor(teacher, weights, budget.transfer_steps)
    return TransferPeriod(None, records)


def _stacked_layers(actor: torch.nn.Module) -> list[torch.Tensor]:
    """A ``GaussianPolicy``'s linear layers as one stacked member ``[W (in, out), b (1, out)]``."""
    layers = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)]
    params: list[torch.Tensor] = []
    for layer in layers:
        params += [layer.weight.detach().T.contiguous(), layer.bias.detach().unsqueeze(0)]
    return params


def _teacher(
    trainer: SACTrainer, plans: Plans
) -> Callable[[NDArray[np.float32]], NDArray[np.float32]]:
    """The guides' actions in the policy's [-1, 1] units for stored states ``(S, n, d)``."""
    rows = np.array([plan is not None for plan in plans])

    def teach(obs: NDArray[np.float32]) -> NDArray[np.float32]:
        n_seeds, n, _ = obs.shape
        unit = np.zeros((n_seeds, n, trainer.act_dim), np.float32)
        for i, plan in enumerate(plans):
            if plan is not None and rows[i]:
                unit[i] = trainer.scaler.to_unit(plan.guide(obs[i]))
        return unit

    return teach


BC_BATCH = 256
BC_KEY = 2_718_281


def clone_actor(
    trainer: SACTrainer,
    teacher: Callable[[NDArray[np.float32]], NDArray[np.float32]],
    seeds: Sequence[bool],
    updates: int,
    stop: StopCheck,
) -> None:
    """Fit the flagged seeds' actors to the teacher on their stored states (MSE of ``tanh μ``).

    The states are every row in the buffer (the sampling phase's and the judge's); rows are
    drawn from each seed's own stream, and only the flagged seeds change.
    """
    buffer = trainer.buffer
    states = np.ascontiguousarray(buffer.storage[:, : buffer.size, buffer.obs_cols])
    targets = torch.from_numpy(teacher(states))
    states_t = torch.from_numpy(states)
    generators = [
        torch.Generator().manual_seed(derive_seed(seed, Stream.UPDATE_NOISE, BC_KEY))
        for seed in trainer.seeds
    ]
    agent = trainer.agent
    optimizer = FusedAdam(agent.actor, agent.config.actor_lr)
    weights = torch.tensor([1.0 if flag else 0.0 for flag in seeds])
    with agent.only_members(seeds):
        for done in range(updates):
            rows = torch.stack([
                torch.randint(buffer.size, (BC_BATCH,), generator=g) for g in generators
            ])  # fmt: skip
            obs = torch.gather(states_t, 1, rows[..., None].expand(-1, -1, states_t.shape[-1]))
            goal = torch.gather(targets, 1, rows[..., None].expand(-1, -1, targets.shape[-1]))
            mean, _ = agent._policy_head(obs)
            loss = ((torch.tanh(mean) - goal).square().mean(dim=(1, 2)) * weights).sum()
            optimizer.step(torch.autograd.grad(loss, agent.actor))
            if done % 100 == 0 and stop():
                break


# ------------------------------------------------------------------------------- roll-in
class RollIn:
    """JSRL's curriculum over the guide's horizon ``h``, per seed.

    ``h`` starts at ``horizon`` steps (the env's episode limit) in ``stages`` equal stages;
    a seed moves to the next stage when one of its episodes (the guide's ``h`` steps, then
    its own) returns at least ``tolerance`` × the guide's judged return. Whatever the
    curriculum, ``h`` is at most ``horizon × (1 − elapsed / period)``, so the guide has
    handed over by the period's end.
    """

    def __init__(
        self,
        trainer: SACTrainer,
        plans: Plans,
        guide_returns: Sequence[float | None],
        horizon: int,
        period: int,
        stages: int = 10,
        tolerance: float = 0.9,
    ) -> None:
        self.trainer, self.plans = trainer, list(plans)
        self.guide_returns = list(guide_returns)
        self.horizon, self.period, self.stages, self.tolerance = horizon, period, stages, tolerance
        self.start_step = trainer.num_steps
        self.stage = np.zeros(len(plans), dtype=np.int64)
        self.seen = [len(e) for e in trainer.episodes]
        self.horizons = np.zeros(len(plans), dtype=np.int64)
        self._begin_episodes(np.ones(len(plans), dtype=bool))

    def _threshold(self, i: int) -> float:
        reference = self.guide_returns[i]
        if reference is None:
            return float("inf")
        return reference * self.tolerance if reference >= 0 else reference / self.tolerance

    def _begin_episodes(self, which: NDArray[np.bool_]) -> None:
        elapsed = self.trainer.num_steps - self.start_step
        cap = int(self.horizon * max(0.0, 1.0 - elapsed / max(1, self.period)))
        by_stage = (self.horizon * (self.stages - self.stage)) // self.stages
        self.horizons = np.where(which, np.minimum(by_stage, cap), self.horizons)

    def act_some(
        self, obs: NDArray[np.float32], episode_steps: NDArray[np.int64]
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """The guide acts while a seed's episode is younger than its ``h``."""
        starting = episode_steps == 0
        for i, episodes in enumerate(self.trainer.episodes):
            for _, episode_return, _ in episodes[self.seen[i] :]:
                if episode_return >= self._threshold(i):
                    self.stage[i] = min(self.stages, self.stage[i] + 1)
            self.seen[i] = len(episodes)
        if starting.any():
            self._begin_episodes(starting)
        planned = np.array([plan is not None for plan in self.plans])
        acting = planned & (episode_steps < self.horizons)
        if not acting.any():
            return np.zeros((len(self.plans), self.trainer.act_dim), np.float32), acting
        return _guide_actions(self.plans, obs, acting), acting


def roll_in_mode(
    trainer: SACTrainer,
    plans: Plans,
    budget: TransferBudget,
    stop: StopCheck,
    guide_returns: GuideReturns = None,
) -> TransferPeriod:
    """The guides roll each episode in; the target's actors take over (see :class:`RollIn`)."""
    horizon = trainer.env_info.max_episode_steps or 1000
    returns = list(guide_returns) if guide_returns is not None else [None] * len(plans)
    roll_in = RollIn(trainer, plans, returns, int(horizon), budget.transfer_steps)
    return TransferPeriod(roll_in, [None] * len(plans))


Mode = Callable[[SACTrainer, Plans, TransferBudget, StopCheck, GuideReturns], TransferPeriod]
"""A mode's set-up: it may change the trainer, and says who acts during the period."""
MODES: dict[str, Mode] = {
    "seed": seed_mode,
    "warm-start": warm_start_mode,
    "roll-in": roll_in_mode,
}
"""Each transfer mode's set-up (``TRANSFER_MODES`` names them)."""


def set_up_period(
    mode: str,
    trainer: SACTrainer,
    plans: Plans,
    budget: TransferBudget,
    stop: StopCheck,
    guide_returns: GuideReturns = None,
) -> TransferPeriod:
    """Run ``mode``'s set-up for the transfer period (``guide_returns``: the judge's)."""
    if mode not in MODES:
        raise ValueError(f"unknown transfer_mode {mode!r}; use one of {', '.join(TRANSFER_MODES)}")
    return MODES[mode](trainer, plans, budget, stop, guide_returns)


__all__ = [
    "MODES",
    "TRANSFER_MODES",
    "Plans",
    "RollIn",
    "TransferMode",
    "TransferPeriod",
    "clone_actor",
    "roll_in_mode",
    "seed_mode",
    "set_up_period",
    "warm_start_mode",
]
