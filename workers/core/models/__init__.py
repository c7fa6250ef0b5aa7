"""Reward and transition models used by the dynamics similarity (seed §5.2, Table A.1)."""

from workers.core.models.regression import ModelConfig, Regressors, TrainingHistory, train_models

__all__ = ["ModelConfig", "Regressors", "TrainingHistory", "train_models"]
