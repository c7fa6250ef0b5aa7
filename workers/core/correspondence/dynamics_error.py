"""How well a map's transitions agree with the source's transition model.

For target transitions ``(s, a, s')`` and maps ``m_S = f_S⁻¹ ∘ g_S``, ``m_A = f_A⁻¹ ∘ g_A``
into the source, a map that respects the dynamics satisfies
``Φ̂_X(m_S(s), m_A(a)) ≈ m_S(s')`` (dynamics cycle-consistency, Zhang et al., ICLR 2021). The
error is reported relative to the mapped change itself::

    ratio = mean ‖Φ̂_X(m_S(s), m_A(a)) − m_S(s')‖² / mean ‖m_S(s) − m_S(s')‖²

so it does not depend on the map's scale: 0 is a perfect map, 1 is no better than predicting
that nothing moves, and a map that sends every state to one point (no change to predict) is
``collapsed``. The source model on its own data (:func:`model_floor`) is the best a map can
reach. All points are normalised (each side with its own dataset's bounds).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import Regressors
from workers.core.similarity.dynamics import TargetToSource

COLLAPSED_CHANGE = 1e-10
"""Mean squared mapped change below which a map counts as collapsed."""


@dataclass(frozen=True)
class DynamicsError:
    """The dynamics cycle-consistency of one map on a set of target transitions."""

    ratio: float
    """``model_error / change`` (``inf`` for a collapsed map)."""
    model_error: float
    """Mean squared gap between the model's next state and the mapped next state."""
    change: float
    """Mean squared mapped change ``‖m_S(s) − m_S(s')‖²``."""
    n_rows: int

    @property
    def collapsed(self) -> bool:
        """Whether the map moves (almost) nothing: no change for the model to predict."""
        return self.change < COLLAPSED_CHANGE

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (``ratio`` ``None`` where collapsed)."""
        return {
            "ratio": None if self.collapsed else self.ratio,
            "model_error": self.model_error,
            "change": self.change,
            "n_rows": self.n_rows,
            "collapsed": self.collapsed,
        }


def error_of(
    states: NDArray[np.floating],
    actions: NDArray[np.floating],
    next_states: NDArray[np.floating],
    source_models: Regressors,
) -> DynamicsError:
    """:class:`DynamicsError` of transitions already in the source's normalised space."""
    inputs = np.concatenate([states, actions], axis=1)
    predicted = source_models.predict("transition", inputs).astype(np.float64)
    next_states = np.asarray(next_states, np.float64)
    model_error = float(np.mean(np.sum((predicted - next_states) ** 2, axis=1)))
    change = float(np.mean(np.sum((np.asarray(states, np.float64) - next_states) ** 2, axis=1)))
    ratio = model_error / change if change >= COLLAPSED_CHANGE else float("inf")
    return DynamicsError(ratio, model_error, change, len(states))


def dynamics_error(
    target: PreparedData,
    state_map: TargetToSource,
    action_map: TargetToSource,
    source_models: Regressors,
    rows: NDArray[np.int64] | None = None,
) -> DynamicsError:
    """The dynamics error of ``(state_map, action_map)`` on the target's transitions.

    Args:
        target: The target's normalised transitions.
        state_map: Target states into the source's (``y_to_x``).
        action_map: Target actions into the source's.
        source_models: ``Φ̂_X`` (``"transition"``) of the source.
        rows: The transitions to use (all by default).
    """
    chosen = slice(None) if rows is None else rows
    with torch.no_grad():
        states = state_map.y_to_x(target.obs[chosen])
        next_states = state_map.y_to_x(target.next_obs[chosen])
        actions = action_map.y_to_x(target.actions[chosen])
    return error_of(states, actions, next_states, source_models)


def model_floor(source: PreparedData, source_models: Regressors) -> DynamicsError:
    """The source model's error on the source's own data: what a perfect map would score."""
    return error_of(source.obs, source.actions, source.next_obs, source_models)
