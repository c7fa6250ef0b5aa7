"""A single seed's trained actor as a standalone policy: the knowledge base's "policy" entry.

Saved as two files: ``policy.pt`` (a ``state_dict`` of tensors only, loadable with
``weights_only=True``) and ``policy.json`` (everything needed to rebuild the module).
"""

from __future__ import annotations

import itertools
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor, nn


@dataclass(frozen=True)
class PolicyConfig:
    """What rebuilds a :class:`GaussianPolicy`."""

    obs_dim: int
    act_dim: int
    hidden_sizes: tuple[int, ...]
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]
    log_std_min: float = -20.0
    log_std_max: float = 2.0


class GaussianPolicy(nn.Module):
    """tanh-squashed Gaussian actor of one seed, acting in the environment's action units."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self._config = config
        sizes = [config.obs_dim, *config.hidden_sizes, 2 * config.act_dim]
        layers: list[nn.Module] = []
        for i, (fan_in, fan_out) in enumerate(itertools.pairwise(sizes)):
            layers.append(nn.Linear(fan_in, fan_out))
            if i < len(sizes) - 2:
                layers.append(nn.ReLU())
        self.net = nn.Sequential(*layers)
        self.register_buffer("action_low", torch.tensor(config.action_low, dtype=torch.float32))
        self.register_buffer("action_high", torch.tensor(config.action_high, dtype=torch.float32))

    @property
    def config(self) -> PolicyConfig:
        """Sizes and bounds the network was built with (read-only)."""
        return self._config

    def forward(self, obs: Tensor) -> Tensor:
        """Deterministic action ``low + (tanh(μ) + 1)/2 · (high - low)`` for ``obs (..., d)``."""
        mean = self.net(obs)[..., : self.config.act_dim]
        unit = torch.tanh(mean)
        low, high = self.get_buffer("action_low"), self.get_buffer("action_high")
        return low + (unit + 1.0) * 0.5 * (high - low)

    @torch.no_grad()
    def act(self, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """Numpy in, numpy out: ``(d,)`` or ``(n, d)`` observations to actions."""
        action: NDArray[np.float32] = self(torch.as_tensor(np.asarray(obs, np.float32))).numpy()
        return action

    @classmethod
    def from_stacked(
        cls, config: PolicyConfig, actor_params: list[Tensor], seed_index: int
    ) -> GaussianPolicy:
        """Extract member ``seed_index`` of stacked actor parameters ``[W0, b0, ...]``."""
        policy = cls(config)
        linears = [m for m in policy.net if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for layer, (w, b) in zip(
                linears, zip(actor_params[::2], actor_params[1::2], strict=True), strict=True
            ):
                layer.weight.copy_(w[seed_index].T)
                layer.bias.copy_(b[seed_index, 0])
        return policy

    def save(self, directory: str | Path) -> Path:
        """Write ``policy.pt`` and ``policy.json`` into ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        torch.save(self.state_dict(), directory / "policy.pt")
        (directory / "policy.json").write_text(json.dumps(asdict(self.config), indent=2))
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> GaussianPolicy:
        """Rebuild a policy saved by :meth:`save`."""
        directory = Path(directory)
        values: dict[str, Any] = json.loads((directory / "policy.json").read_text())
        for key in ("hidden_sizes", "action_low", "action_high"):
            values[key] = tuple(values[key])
        policy = cls(PolicyConfig(**values))
        state = torch.load(directory / "policy.pt", weights_only=True)
        policy.load_state_dict(state)
        return policy.eval()
