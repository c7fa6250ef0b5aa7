"""The learning curve of a :class:`~workers.core.sac.trainer.SACTrainer` (also in checkpoints)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


@dataclass
class LearningCurve:
    """Evaluation returns by env step: ``returns[k]`` is ``(S, eval_episodes)`` at ``steps[k]``."""

    steps: list[int] = field(default_factory=list)
    returns: list[NDArray[np.float64]] = field(default_factory=list)

    def mean_returns(self) -> NDArray[np.float64]:
        """Mean over evaluation episodes, ``(n_points, S)``."""
        if not self.returns:
            return np.zeros((0, 0))
        return np.stack([r.mean(axis=1) for r in self.returns])
