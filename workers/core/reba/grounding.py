"""Ground a trained ReBA pair in the source's dynamics: the maps must explain the target's data.

ReBA's terms (Eq. 5.4-5.11) see the two spaces one at a time and join them only through
reward-matched pairs, and they are all unchanged by any isometry of the codes: on a twin (the
same env on both sides) they leave open which of many maps that keep each side's geometry and
pair equal rewards is learned, and the learned one is as far from the identity as shuffled
rows (``bench.twin_map``). The seed is silent on this.

Grounding adds, after ReBA, the consistency Eq. 5.12 itself measures: mapped through the
state map ``h_S = f_S⁻¹ ∘ g_S`` and the action map ``h_A = f_A⁻¹ ∘ g_A``, a target transition
``(s, a, r, s')`` should be one that the source's models predict,

``L_ground = ‖Φ̂_X(h_S(s), h_A(a)) − h_S(s')‖² + (R̂_X(h_S(s), h_A(a)) − r)²``

(means over variables and batch, normalised units; the source's models are frozen). It is
trained jointly for both spaces, beside each space's own Eq. 5.14 on its matched pairs, so
the codes stay an alignment and the maps stay invertible:
``L = L_ReBA(states) + L_ReBA(actions) + μ · L_ground``. The identity is a map of a twin that
makes ``L_ground`` as small as the source's models allow; a map that only pairs equal rewards
is not, because it breaks the dynamics. Where the spaces differ, it asks of the maps what a
transferred policy needs: that acting through them moves the source the way the target moves.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import Regressors
from workers.core.nn.flat import adaptive_gradient_clip
from workers.core.nn.optim import FusedAdam
from workers.core.reba.alignment import (
    AlignmentSide,
    SpaceAlignment,
    geometry_batch,
    reba_batch_loss,
)
from workers.core.seeding import Stream, torch_generator
from workers.core.stopping import StopCheck, StopPoller

GROUNDING_TERMS = ("dynamics", "reward", "reba_states", "reba_actions", "total")


@dataclass
class GroundingHistory:
    """Mean loss terms before and after grounding, and its length."""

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


def grounding_loss(
    states: SpaceAlignment,
    actions: SpaceAlignment,
    source_models: Regressors,
    obs: Tensor,
    acts: Tensor,
    rewards: Tensor,
    next_obs: Tensor,
) -> tuple[Tensor, Tensor]:
    """The dynamics and reward terms of ``L_ground`` on a batch of target transitions.

    Args:
        states: The state alignment (X = source, Y = target).
        actions: The action alignment.
        source_models: ``R̂_X`` (``"reward"``) and ``Φ̂_X`` (``"transition"``), frozen.
        obs: Target states ``s``, ``(B, |S_Y|)``, normalised.
        acts: Target actions ``a``, ``(B, |A_Y|)``.
        rewards: Target rewards ``r``, ``(B,)``.
        next_obs: Target next states ``s'``, ``(B, |S_Y|)``.
    """
    batch = obs.shape[0]
    mapped = states.decode("f_inv", states.encode("g", torch.cat([obs, next_obs])))
    s_x, next_x = mapped[:batch], mapped[batch:]
    a_x = actions.decode("f_inv", actions.encode("g", acts))
    inputs = torch.cat([s_x, a_x], dim=1)
    predicted_next = source_models.nets.forward("transition", inputs)
    predicted_reward = source_models.nets.forward("reward", inputs)[:, 0]
    dynamics = (predicted_next - next_x).square().mean()
    reward = (predicted_reward - rewards).square().mean()
    return dynamics, reward


def ground_alignments(
    states: SpaceAlignment,
    actions: SpaceAlignment,
    source: PreparedData,
    target: PreparedData,
    source_models: Regressors,
    pairs: tuple[NDArray[np.int64], NDArray[np.int64]],
    updates: int,
    weight: float,
    lr: float,
    seed: int = 0,
    should_stop: StopCheck | None = None,
) -> GroundingHistory:
    """Fine-tune both alignments, in place, on ``L_ReBA(S) + L_ReBA(A) + weight · L_ground``.

    Args:
        states: The trained state alignment; its networks are updated.
        actions: The trained action alignment; its networks are updated.
        source: X's normalised data (for its side of Eq. 5.14).
        target: Y's normalised data: Eq. 5.14's other side and ``L_ground``'s transitions.
        source_models: ``R̂_X`` and ``Φ̂_X``; not updated.
        pairs: The reward-matched pairs ReBA trained on.
        updates: Updates to run (one batch of pairs and one of transitions each).
        weight: ``μ``, the weight of ``L_ground``.
        lr: Adam's learning rate for the fine-tuning.
        seed: Seeds the batches.
        should_stop: Asked at most every ``POLL_SECONDS``; ``True`` ends the fine-tuning with
            ``stopped`` set (the networks keep the updates made so far).
    """
    started = time.perf_counter()
    history = GroundingHistory()
    config, device = states.config, states.device
    models = source_models.to(str(device))

    def tensor(values: NDArray[np.floating]) -> Tensor:
        return torch.from_numpy(np.ascontiguousarray(values, dtype=np.float32)).to(device)

    sides = {
        "states": (
            states,
            AlignmentSide(source.obs, source.rewards, source.state_neighbours),
            AlignmentSide(target.obs, target.rewards, target.state_neighbours),
            tensor(source.obs),
            tensor(target.obs),
        ),
        "actions": (
            actions,
            AlignmentSide(source.actions, source.rewards, source.action_neighbours),
            AlignmentSide(target.actions, target.rewards, target.action_neighbours),
            tensor(source.actions),
            tensor(target.actions),
        ),
    }
    rx, ry = tensor(source.rewards), tensor(target.rewards)
    next_y = tensor(target.next_obs)
    pair_x, pair_y = torch.from_numpy(pairs[0]), torch.from_numpy(pairs[1])
    optimizers = {name: FusedAdam([side[0].nets.flat], lr) for name, side in sides.items()}
    generator = torch_generator(seed, Stream.UPDATE_NOISE)
    poller = StopPoller(should_stop)
    window = max(1, updates // 100)
    first = torch.zeros(len(GROUNDING_TERMS), device=device)
    last = torch.zeros(len(GROUNDING_TERMS), device=device)
    for update in range(updates):
        if poller.poll():
            history.stopped = True
            break
        chosen = torch.randint(len(pair_x), (config.batch_size,), generator=generator)
        ix, iy = pair_x[chosen], pair_y[chosen]
        rows = torch.randint(len(target), (config.batch_size,), generator=generator).to(device)
        reba_terms = []
        for alignment, x_side, y_side, x, y in sides.values():
            geometry = geometry_batch(config, x_side, y_side, x, y, ix, iy, generator)
            jx, jy = ix.to(device), iy.to(device)
            reba_terms.append(reba_batch_loss(alignment, x[jx], y[jy], rx[jx], ry[jy], geometry))
        y_obs, y_act = sides["states"][4], sides["actions"][4]
        dynamics, reward = grounding_loss(
            states, actions, models, y_obs[rows], y_act[rows], ry[rows], next_y[rows]
        )
        total = reba_terms[0][-1] + reba_terms[1][-1] + weight * (dynamics + reward)
        flats = [side[0].nets.parameters for side in sides.values()]
        grads = torch.autograd.grad(total, [p for group in flats for p in group])
        offset = 0
        for name, (alignment, *_) in sides.items():
            count = len(alignment.nets.parameters)
            grad = torch.cat([g.reshape(-1) for g in grads[offset : offset + count]])
            offset += count
            grad = adaptive_gradient_clip(
                alignment.nets.flat,
                grad,
                alignment.nets.unit_ids,
                alignment.nets.n_units,
                config.agc_clipping,
            )
            optimizers[name].step([grad])
        terms = torch.stack([dynamics, reward, reba_terms[0][-1], reba_terms[1][-1], total])
        if update < window:
            first += terms.detach()
        if update >= updates - window:
            last += terms.detach()
        history.updates = update + 1
    history.first = dict(zip(GROUNDING_TERMS, (first / window).tolist(), strict=True))
    history.last = dict(zip(GROUNDING_TERMS, (last / window).tolist(), strict=True))
    history.seconds = time.perf_counter() - started
    return history
