"""Dynamics-based inter-task similarity, Eq. 5.12, exactly as written.

``Sim(T_X, T_Y) = 1 - Σ_{D_Y} Σ_{(a'_x, a'_y)} |R̂_X(s'_x, a'_x) - R̂_Y(s'_y, a'_y)| / (|D_Y| |A_x|)``
with ``s'_x = Φ̂_X(f_S⁻¹(g_S(s_y)), f_A⁻¹(g_A(a_y)))``, ``A_y ~ U(A_Y)`` and
``A_x = f_A⁻¹(g_A(A_y))``. X is the source, Y the target; everything is in normalised units
(rewards in [0, 1], so a score near 1 means near-identical reward landscapes).

``A_y`` is one set of ``n_actions`` actions drawn uniformly from the target's action box
(uniform in normalised units) and shared by every row, as the equation writes it.

The score is computed where the target's reward model lives (``ModelConfig.device``); the
source's models are moved there if they are elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch
from numpy.typing import NDArray

from workers.core.knowledge.prepared import PreparedData
from workers.core.models.regression import Regressors
from workers.core.seeding import Stream, numpy_generator
from workers.core.stopping import StopCheck, StopPoller

ROWS_PER_CHUNK = 8192


class TargetToSource(Protocol):
    """A map of normalised target points into the source space (``f⁻¹ ∘ g``)."""

    def y_to_x(self, y: NDArray[np.floating]) -> NDArray[np.float32]:
        """Target points ``(n, |Y|)`` to source points ``(n, |X|)``."""
        ...


@dataclass(frozen=True)
class SimilarityResult:
    """Eq. 5.12's score and what it was made of."""

    score: float
    """``1 - mean_reward_gap``."""
    mean_reward_gap: float
    """Mean of ``|R̂_X(s'_x, a'_x) - R̂_Y(s'_y, a'_y)|`` over rows and sampled actions."""
    n_rows: int
    """``|D_Y|``: target transitions used."""
    n_actions: int
    """``|A_y|``: sampled target actions per row."""
    reference_scores: dict[str, float] = field(default_factory=dict)
    """Eq. 5.12 with the same models and hand-made maps in place of the alignment
    (:mod:`workers.core.similarity.references`): ``"collapse"``, ``"uniform"`` and, where the
    spaces match, ``"identity"`` and ``"identity_env"``."""
    mapping: str = "reba"
    """Which map ``score`` is of: ``"reba"`` (the learned alignment), or ``"identity"`` /
    ``"identity_env"`` (where the spaces match and it scored higher:
    :mod:`workers.core.transfer.candidates`)."""
    learned_score: float | None = None
    """The learned alignment's score when ``score`` is another map's (``None``: ``score``
    is the learned one's)."""
    dynamics_errors: dict[str, float | None] = field(default_factory=dict)
    """Each candidate map's dynamics error ratio on the target's transitions
    (:mod:`workers.core.correspondence.dynamics_error`; ``None``: collapsed), by map name:
    ``"reba"``, ``"identity_env"`` and ``"dynamics"`` where they exist. Empty where the
    budget fits no dynamics map: Eq. 5.12 alone then picks the map."""

    @property
    def margin(self) -> float | None:
        """``score - reference_scores["collapse"]`` (``None`` without references)."""
        collapse = self.reference_scores.get("collapse")
        return None if collapse is None else self.score - collapse

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``margin`` included; :meth:`from_dict` reads it back)."""
        return {
            "score": self.score,
            "mean_reward_gap": self.mean_reward_gap,
            "n_rows": self.n_rows,
            "n_actions": self.n_actions,
            "reference_scores": dict(self.reference_scores),
            "margin": self.margin,
            "mapping": self.mapping,
            "learned_score": self.score if self.learned_score is None else self.learned_score,
            "dynamics_errors": dict(self.dynamics_errors),
        }

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SimilarityResult:
        """Inverse of :meth:`to_dict`."""
        return cls(
            float(values["score"]),
            float(values["mean_reward_gap"]),
            int(values["n_rows"]),
            int(values["n_actions"]),
            {k: float(v) for k, v in values.get("reference_scores", {}).items()},
            str(values.get("mapping", "reba")),
            _learned_score(values),
            {
                k: None if v is None else float(v)
                for k, v in (values.get("dynamics_errors") or {}).items()
            },
        )


def _learned_score(values: dict[str, Any]) -> float | None:
    """``learned_score`` of a :meth:`SimilarityResult.to_dict`, ``None`` where it is ``score``."""
    learned = values.get("learned_score")
    if learned is None or values.get("mapping", "reba") == "reba":
        return None
    return float(learned)


def dynamics_similarity(
    target: PreparedData,
    state_alignment: TargetToSource,
    action_alignment: TargetToSource,
    source_models: Regressors,
    target_models: Regressors,
    n_actions: int = 10,
    seed: int = 0,
    should_stop: StopCheck | None = None,
) -> SimilarityResult:
    """Eq. 5.12 between a source (its models) and a target (its data and reward model).

    Args:
        target: The target's normalised transitions ``D_Y``.
        state_alignment: States; X = source, Y = target (a ``SpaceAlignment`` or a
            reference map).
        action_alignment: Actions; X = source, Y = target.
        source_models: ``R̂_X`` as ``"reward"`` and ``Φ̂_X`` as ``"transition"``.
        target_models: ``R̂_Y`` as ``"reward"``.
        n_actions: ``|A_y|``.
        seed: Seeds the draw of ``A_y``.
        should_stop: Asked between chunks of ``ROWS_PER_CHUNK`` rows (at most every
            ``POLL_SECONDS``).

    Raises:
        StoppedError: ``should_stop`` said so before every row was scored.
    """
    if n_actions < 1:
        raise ValueError(f"n_actions must be at least 1, not {n_actions}")
    if len(target) == 0:
        raise ValueError("the target dataset is empty")
    sampled_y = numpy_generator(seed, Stream.EVALUATION).random(
        (n_actions, target.act_dim), dtype=np.float32
    )
    sampled_x = action_alignment.y_to_x(sampled_y)  # A_x = f_A⁻¹(g_A(A_y))
    device = target_models.device
    source_models = source_models.to(str(device))
    a_x = torch.from_numpy(sampled_x).to(device)
    a_y = torch.from_numpy(sampled_y).to(device)
    gap_sum = 0.0
    poller = StopPoller(should_stop)
    for start in range(0, len(target), ROWS_PER_CHUNK):
        poller.check()
        stop = start + ROWS_PER_CHUNK
        s_x = torch.from_numpy(state_alignment.y_to_x(target.obs[start:stop])).to(device)
        act_x = torch.from_numpy(action_alignment.y_to_x(target.actions[start:stop])).to(device)
        next_x = source_models.predict_tensor("transition", torch.cat([s_x, act_x], dim=1))
        next_y = torch.from_numpy(target.next_obs[start:stop]).to(device)
        rows = len(next_x)
        # Every row against every sampled action: (rows · |A|, ·) in one pass per model.
        inputs_x = torch.cat([next_x.repeat_interleave(n_actions, 0), a_x.repeat(rows, 1)], 1)
        inputs_y = torch.cat([next_y.repeat_interleave(n_actions, 0), a_y.repeat(rows, 1)], 1)
        r_x = source_models.predict_tensor("reward", inputs_x)
        r_y = target_models.predict_tensor("reward", inputs_y)
        gap_sum += float((r_x - r_y).abs().sum())
    gap = gap_sum / (len(target) * n_actions)
    return SimilarityResult(1.0 - gap, gap, len(target), n_actions)
