"""SAC hyperparameters; the defaults are the seed's Table A.3."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from workers.core.configs import config_from_dict, config_to_dict


@dataclass(frozen=True)
class SACConfig:
    """Soft Actor-Critic settings (Haarnoja et al. 2018; seed Table A.3 by default)."""

    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layers of the actor and of each critic (Table A.3: 2 × 64 ReLU)."""

    actor_lr: float = 1e-3
    """Adam learning rate of the actor (Table A.3)."""

    critic_lr: float = 1e-3
    """Adam learning rate of the twin critics (Table A.3)."""

    alpha_lr: float = 1e-3
    """Adam learning rate of the log-temperature (Table A.3, "Learning Rate α")."""

    batch_size: int = 64
    """Transitions per gradient update (Table A.3)."""

    gamma: float = 0.99
    """Discount factor (Table A.3)."""

    tau: float = 0.005
    """Polyak coefficient of the target critics (Table A.3)."""

    learning_starts: int = 100
    """Warm-up: this many env steps with uniform random actions before the first update
    (Table A.3, "Initial Replay" / "Warm up Transitions")."""

    buffer_size: int = 1_000_000
    """Replay capacity per seed; the oldest transitions are overwritten beyond it."""

    updates_per_step: int = 1
    """Gradient updates per env step once warm-up is over (one, as in the seed)."""

    init_alpha: float = 1.0
    """Initial temperature α (SB3 and CleanRL start at 1)."""

    target_entropy: float | None = None
    """Entropy target of the learned temperature; ``None`` means ``-|A|``."""

    log_std_min: float = -20.0
    """Lower clamp of the actor's log standard deviation (as SB3)."""

    log_std_max: float = 2.0
    """Upper clamp of the actor's log standard deviation (as SB3)."""

    eval_every: int = 1000
    """Evaluate every this many env steps (and at step 0); 0 disables evaluation."""

    eval_episodes: int = 5
    """Deterministic episodes per evaluation, in a separate env per episode."""

    rng_pool_updates: int = 256
    """Updates' worth of replay indices and Gaussian noise drawn per seed at once
    (fewer small RNG calls in the hot loop; the stream per seed is unchanged by batching)."""

    def __post_init__(self) -> None:
        positive = {
            "batch_size": self.batch_size,
            "buffer_size": self.buffer_size,
            "updates_per_step": self.updates_per_step,
            "eval_episodes": self.eval_episodes,
            "rng_pool_updates": self.rng_pool_updates,
        }
        for name, value in positive.items():
            if value < 1:
                raise ValueError(f"{name} must be at least 1, not {value}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], not {self.tau}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], not {self.gamma}")
        if self.learning_starts < 0 or self.eval_every < 0:
            raise ValueError("learning_starts and eval_every must be non-negative")
        if self.init_alpha <= 0:
            raise ValueError("init_alpha must be positive")
        if not self.hidden_sizes or any(h < 1 for h in self.hidden_sizes):
            raise ValueError("hidden_sizes must be a non-empty tuple of positive sizes")

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form, as recorded with every run."""
        return config_to_dict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SACConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        return config_from_dict(cls, values, "SAC")
