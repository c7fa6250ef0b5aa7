"""Refining a matched state map's scales and offsets by the dynamics, both ways.

A matched map sends each source variable from one target variable with a scale and an offset
taken from the two sampling phases' moments (:mod:`~workers.core.correspondence.matching`);
two seeds' first steps differ, and so do those moments. The refinement moves only those
scales and offsets (the structure stays; the action map stays) to make the map's transitions
agree with the dynamics in both directions (the cycle of Zhang et al., ICLR 2021):

* forward: target transitions mapped into the source through ``m_S``, against ``Φ̂_X``;
* backward: the source's sampling-phase transitions mapped into the target through
  ``m_S⁻¹``, against ``Φ̂_Y``, a transition model fitted on the target's data;

each as the scale-free ratio of :mod:`~workers.core.correspondence.dynamics_error`. One way
alone is gamed: on the HalfCheetah twin it drove the ratio below the true map's (0.027 against
0.042) while the state error stayed at 0.03 and the skill fell; both ways stopped at the true
map's ratio (0.044) with a third of the state error (``docs/results.md``).
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from workers.core.correspondence.affine import AffineMap
from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import ModelConfig, Regressors, train_models
from workers.core.stopping import StopCheck, StoppedError

Transitions = tuple[Tensor, Tensor, Tensor]
"""``(s, a, s')`` rows."""


def target_transition_model(
    target: PreparedData, config: ModelConfig, seed: int, should_stop: StopCheck | None = None
) -> Regressors:
    """``Φ̂_Y``: a transition model of the target's normalised data (``"transition"``).

    Raises:
        StoppedError: ``should_stop`` said so before the model was fitted.
    """
    models, history = train_models(
        target.state_action(), {"transition": target.next_obs}, config, seed, should_stop
    )
    if history.stopped:
        raise StoppedError("fitting the target's transition model was stopped")
    return models


def transition_ratio(
    states: Tensor, actions: Tensor, next_states: Tensor, model: Regressors
) -> Tensor:
    """``mean ‖Φ̂(s, a) − s'‖² / mean ‖s − s'‖²`` of transitions in ``model``'s space."""
    predicted = model.nets.forward("transition", torch.cat([states, actions], dim=1))
    error = (predicted - next_states).square().sum(dim=1).mean()
    return error / ((states - next_states).square().sum(dim=1).mean() + 1e-12)


def two_way_ratio(
    state_map: tuple[Tensor, Tensor],
    action_map: AffineMap,
    target_rows: Transitions,
    source_rows: Transitions,
    models: tuple[Regressors, Regressors],
    target_mean: Tensor,
) -> Tensor:
    """Forward ratio (target rows, ``Φ̂_X``) plus backward ratio (source rows, ``Φ̂_Y``).

    Backward, the target variables the map reads nothing from (a padded twin's noise) are set
    to the target data's mean and left out of the ratio: nothing in the source says where
    they go.
    """
    matrix, bias = state_map
    source_model, target_model = models
    to_source = torch.tensor(action_map.matrix, dtype=torch.float32)
    to_source_bias = torch.tensor(action_map.bias, dtype=torch.float32)
    s, a, s_next = target_rows
    forward = transition_ratio(
        s @ matrix.T + bias, a @ to_source.T + to_source_bias, s_next @ matrix.T + bias,
        source_model,
    )  # fmt: skip
    used = matrix.detach().abs().sum(dim=0) > 0
    inverse = torch.linalg.pinv(matrix)
    x, u, x_next = source_rows

    def back(points: Tensor) -> Tensor:
        return torch.where(used, (points - bias) @ inverse.T, target_mean)

    y, y_next = back(x), back(x_next)
    u_y = (u - to_source_bias) @ torch.linalg.pinv(to_source).T
    predicted = target_model.nets.forward("transition", torch.cat([y, u_y], dim=1))
    error = (predicted - y_next)[:, used].square().sum(dim=1).mean()
    change = (y - y_next)[:, used].square().sum(dim=1).mean()
    return forward + error / (change + 1e-12)


def _rows(data: PreparedData, chosen: NDArray[np.int64] | Tensor) -> Transitions:
    index = np.asarray(chosen)
    return (
        torch.from_numpy(data.obs[index]),
        torch.from_numpy(data.actions[index]),
        torch.from_numpy(data.next_obs[index]),
    )


def refine_scales(
    start: tuple[AffineMap, AffineMap],
    data: tuple[PreparedData, PreparedData],
    rows: tuple[NDArray[np.int64], NDArray[np.int64]],
    models: tuple[Regressors, Regressors],
    steps: tuple[int, int, float],
    generator: torch.Generator,
) -> tuple[AffineMap, AffineMap]:
    """``start`` with its state map's non-zero entries and offsets refined by Adam.

    Args:
        start: The (state, action) maps; the action map is kept as it is.
        data: The (target, source sampling-phase) data.
        rows: The rows of each to fit on.
        models: ``(Φ̂_X, Φ̂_Y)``.
        steps: ``(updates, batch size, learning rate)``.
        generator: Draws the batches.
    """
    states, actions = start
    updates, batch_size, lr = steps
    mask = torch.tensor(states.matrix != 0, dtype=torch.float32)
    matrix = torch.tensor(states.matrix, dtype=torch.float32, requires_grad=True)
    bias = torch.tensor(states.bias, dtype=torch.float32, requires_grad=True)
    optimizer = torch.optim.Adam([matrix, bias], lr=lr)
    target_rows, source_rows = rows
    target_mean = torch.from_numpy(data[0].obs.mean(axis=0))
    for _ in range(updates):
        t = torch.randint(
            len(target_rows), (min(batch_size, len(target_rows)),), generator=generator
        )
        x = torch.randint(
            len(source_rows), (min(batch_size, len(source_rows)),), generator=generator
        )
        loss = two_way_ratio(
            (matrix * mask, bias), actions, _rows(data[0], target_rows[t.numpy()]),
            _rows(data[1], source_rows[x.numpy()]), models, target_mean,
        )  # fmt: skip
        matrix.grad, bias.grad = torch.autograd.grad(loss, [matrix, bias])
        optimizer.step()
    refined = (matrix.detach() * mask).double().numpy()
    return AffineMap(refined, bias.detach().double().numpy()), actions


def invertible(state_map: AffineMap) -> bool:
    """Whether every source variable is fed by some target variable (the backward map exists)."""
    return bool(np.linalg.matrix_rank(state_map.matrix) == state_map.matrix.shape[0])


def two_way_error(
    start: tuple[AffineMap, AffineMap],
    data: tuple[PreparedData, PreparedData],
    rows: tuple[NDArray[np.int64], NDArray[np.int64]],
    models: tuple[Regressors, Regressors],
) -> float:
    """:func:`two_way_ratio` of a map on the given rows (``inf`` where it is singular)."""
    states, actions = start
    if not invertible(states):
        return float("inf")
    with torch.no_grad():
        state_map = (
            torch.tensor(states.matrix, dtype=torch.float32),
            torch.tensor(states.bias, dtype=torch.float32),
        )
        target_mean = torch.from_numpy(data[0].obs.mean(axis=0))
        value = two_way_ratio(
            state_map, actions, _rows(data[0], rows[0]), _rows(data[1], rows[1]), models,
            target_mean,
        )  # fmt: skip
    return float(value)
