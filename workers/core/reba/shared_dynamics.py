"""One latent dynamics for both sides: ReBA's codes must move the same way in X and in Y.

ReBA's terms (Eq. 5.4-5.11) see the two spaces one at a time and join them only through
reward-matched pairs, and they are unchanged by any isometry of either side's codes: on a twin
(the same env on both sides) they leave open which of the many maps that keep each side's
geometry and pair equal rewards is learned, and the learned one is as far from the identity
as shuffled rows (``bench.twin_alignment``). The seed is silent on this.

The shared latent model adds what a transfer needs from a map: that acting through it moves
the source the way the target moves. One small model ``T(z_s, z_a) → z_s'`` and ``ρ(z_s, z_a)
→ r`` on unit codes is trained on both sides' real transitions at once, the source's through
``f_S, f_A`` and the target's through ``g_S, g_A``:

``L_shared = Σ_{side} ‖T(ẑ_s, ẑ_a) − ẑ_s'‖² / mean‖ẑ_s' − ẑ_s‖² + (ρ(ẑ_s, ẑ_a) − r)²``

(``ẑ`` unit codes; the dynamics error relative to that of predicting no move, so that codes
barely moving along a transition do not satisfy it for free). Where the alignment term has
put the two sides' codes in the same region, one model can fit both only if the codes move
alike there, which the identity does on a twin and a rotated map does not. It is trained
jointly for both spaces beside each space's own Eq. 5.14 on its matched pairs, after ReBA:
``L = L_ReBA(states) + L_ReBA(actions) + μ · L_shared``. Every term uses only each side's own
data, so no model is asked about points off its data.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import Tensor

from workers.core.knowledge.prepared import PreparedData
from workers.core.nn.flat import FlatMLPSet, adaptive_gradient_clip
from workers.core.nn.optim import FusedAdam
from workers.core.reba.alignment import (
    AlignmentSide,
    SpaceAlignment,
    geometry_batch,
    reba_batch_loss,
)
from workers.core.seeding import Stream, torch_generator
from workers.core.stopping import StopCheck, StopPoller

SHARED_TERMS = (
    "dynamics_x", "dynamics_y", "reward_x", "reward_y", "reba_states", "reba_actions", "total",
)  # fmt: skip


@dataclass
class SharedDynamicsHistory:
    """Mean loss terms at the start and the end of the fine-tuning, and its length."""

    updates: int = 0
    first: dict[str, float] = field(default_factory=dict)
    """The terms over the first 1 % of updates (at least one)."""
    last: dict[str, float] = field(default_factory=dict)
    """The terms over the last 1 % of updates."""
    seconds: float = 0.0
    stopped: bool = False

    def to_dict(self) -> dict[str, object]:
        """Plain-JSON form."""
        return {
            "updates": self.updates,
            "first": dict(self.first),
            "last": dict(self.last),
            "seconds": round(self.seconds, 2),
            "stopped": self.stopped,
        }


def latent_model(
    state_latent: int, action_latent: int, hidden: int, seed: int, device: torch.device
) -> FlatMLPSet:
    """``T`` (``"dynamics"``) and ``ρ`` (``"reward"``) on ``[ẑ_s, ẑ_a]``, He-initialised."""
    inputs = state_latent + action_latent
    return FlatMLPSet(
        {"dynamics": [inputs, hidden, hidden, state_latent], "reward": [inputs, hidden, hidden, 1]},
        torch_generator(seed, Stream.NETWORK_INIT, 1),
        "he",
        device,
    )


def shared_model_loss(
    states: SpaceAlignment,
    actions: SpaceAlignment,
    model: FlatMLPSet,
    encoder: str,
    obs: Tensor,
    acts: Tensor,
    rewards: Tensor,
    next_obs: Tensor,
) -> tuple[Tensor, Tensor]:
    """One side's dynamics and reward terms of ``L_shared`` on a batch of its transitions.

    Args:
        states: The state alignment (X = source, Y = target).
        actions: The action alignment.
        model: ``T`` and ``ρ`` (:func:`latent_model`).
        encoder: ``"f"`` for source transitions, ``"g"`` for target ones.
        obs: States ``(B, d_s)``, normalised.
        acts: Actions ``(B, d_a)``.
        rewards: Rewards ``(B,)``.
        next_obs: Next states ``(B, d_s)``.
    """
    batch = obs.shape[0]
    codes = F.normalize(states.encode(encoder, torch.cat([obs, next_obs])), dim=-1, eps=1e-8)
    z_s, z_next = codes[:batch], codes[batch:]
    z_a = F.normalize(actions.encode(encoder, acts), dim=-1, eps=1e-8)
    inputs = torch.cat([z_s, z_a], dim=1)
    predicted = z_s + model.forward("dynamics", inputs)  # a move from z_s
    stay = (z_next - z_s).square().sum(-1).mean().detach().clamp_min(1e-8)
    dynamics = (predicted - z_next).square().sum(-1).mean() / stay
    reward = (model.forward("reward", inputs)[:, 0] - rewards).square().mean()
    return dynamics, reward


def share_dynamics(
    states: SpaceAlignment,
    actions: SpaceAlignment,
    source: PreparedData,
    target: PreparedData,
    pairs: tuple[NDArray[np.int64], NDArray[np.int64]],
    updates: int,
    weight: float,
    lr: float,
    seed: int = 0,
    should_stop: StopCheck | None = None,
) -> SharedDynamicsHistory:
    """Fine-tune both alignments, in place, on ``L_ReBA(S) + L_ReBA(A) + weight · L_shared``.

    Args:
        states: The trained state alignment; its networks are updated.
        actions: The trained action alignment; its networks are updated.
        source: X's normalised transitions.
        target: Y's normalised transitions.
        pairs: The reward-matched pairs ReBA trained on.
        updates: Updates to run (a batch of pairs and one of each side's transitions each).
        weight: ``μ``, the weight of ``L_shared``.
        lr: Adam's learning rate (alignments and the latent model).
        seed: Seeds the latent model and the batches.
        should_stop: Asked at most every ``POLL_SECONDS``; ``True`` ends the fine-tuning with
            ``stopped`` set (the networks keep the updates made so far).
    """
    started = time.perf_counter()
    history = SharedDynamicsHistory()
    config, device = states.config, states.device
    model = latent_model(states.latent, actions.latent, 64, seed, device)

    def tensor(values: NDArray[np.floating]) -> Tensor:
        return torch.from_numpy(np.ascontiguousarray(values, dtype=np.float32)).to(device)

    data = {
        name: (tensor(d.obs), tensor(d.actions), tensor(d.rewards), tensor(d.next_obs))
        for name, d in (("f", source), ("g", target))
    }
    spaces = (
        (
            states,
            AlignmentSide(source.obs, source.rewards, source.state_neighbours),
            AlignmentSide(target.obs, target.rewards, target.state_neighbours),
            data["f"][0],
            data["g"][0],
        ),
        (
            actions,
            AlignmentSide(source.actions, source.rewards, source.action_neighbours),
            AlignmentSide(target.actions, target.rewards, target.action_neighbours),
            data["f"][1],
            data["g"][1],
        ),
    )
    rx, ry = data["f"][2], data["g"][2]
    nets = [states.nets, actions.nets, model]
    optimizers = [FusedAdam([n.flat], lr) for n in nets]
    generator = torch_generator(seed, Stream.UPDATE_NOISE, 1)
    pair_x, pair_y = torch.from_numpy(pairs[0]), torch.from_numpy(pairs[1])
    poller = StopPoller(should_stop)
    window = max(1, updates // 100)
    first = torch.zeros(len(SHARED_TERMS), device=device)
    last = torch.zeros(len(SHARED_TERMS), device=device)
    for update in range(updates):
        if poller.poll():
            history.stopped = True
            break
        chosen = torch.randint(len(pair_x), (config.batch_size,), generator=generator)
        ix, iy = pair_x[chosen], pair_y[chosen]
        reba = []
        for alignment, x_side, y_side, x, y in spaces:
            geometry = geometry_batch(config, x_side, y_side, x, y, ix, iy, generator)
            jx, jy = ix.to(device), iy.to(device)
            reba.append(reba_batch_loss(alignment, x[jx], y[jy], rx[jx], ry[jy], geometry)[-1])
        shared = []
        for encoder, (obs, acts, rewards, next_obs) in data.items():
            rows = torch.randint(len(obs), (config.batch_size,), generator=generator).to(device)
            shared.append(
                shared_model_loss(
                    states,
                    actions,
                    model,
                    encoder,
                    obs[rows],
                    acts[rows],
                    rewards[rows],
                    next_obs[rows],
                )  # fmt: skip
            )
        (dyn_x, rew_x), (dyn_y, rew_y) = shared
        total = reba[0] + reba[1] + weight * (dyn_x + dyn_y + rew_x + rew_y)
        grads = torch.autograd.grad(total, [p for n in nets for p in n.parameters])
        offset = 0
        for net, optimizer in zip(nets, optimizers, strict=True):
            count = len(net.parameters)
            grad = torch.cat([g.reshape(-1) for g in grads[offset : offset + count]])
            offset += count
            grad = adaptive_gradient_clip(
                net.flat, grad, net.unit_ids, net.n_units, config.agc_clipping
            )
            optimizer.step([grad])
        terms = torch.stack([dyn_x, dyn_y, rew_x, rew_y, reba[0], reba[1], total]).detach()
        if update < window:
            first += terms
        if update >= updates - window:
            last += terms
        history.updates = update + 1
    history.first = dict(zip(SHARED_TERMS, (first / window).tolist(), strict=True))
    history.last = dict(zip(SHARED_TERMS, (last / window).tolist(), strict=True))
    history.seconds = time.perf_counter() - started
    return history
