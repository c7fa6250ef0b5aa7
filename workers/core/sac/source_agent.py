"""A SAC source's twin Q critics and temperature: what a warm start continues from.

An entry's policy alone lets a target act like the source; to *learn on* from it, the target
also needs critics that already value that policy, or its first updates follow an untrained
critic away from the skill it was given (``workers.core.transfer.modes``). So every SAC entry
keeps, beside ``policy.pt``, its seed's critics, their target networks and its
log-temperature:

``q_critics.pt`` (``torch.save`` of tensors only, loaded with ``weights_only=True``)
    ``critic`` and ``critic_target``: ``[W0 (2, in, out), b0 (2, 1, out), ...]``, the twins
    stacked as the trainer stacks them, inputs ``[s, a]`` with ``a`` in [-1, 1].
``q_critics.json``
    ``obs_dim``, ``act_dim``, ``hidden_sizes``, ``log_alpha``, ``format``.

Entries consolidated before critics were kept have neither file (``KnowledgeEntry.q_critics()``
returns ``None``) and still work everywhere; a warm start from them fits fresh critics first.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

Q_CRITICS = "q_critics"
FORMAT = 1


@dataclass(frozen=True)
class SourceAgent:
    """One seed's twin critics (and their targets) and its temperature."""

    obs_dim: int
    act_dim: int
    hidden_sizes: tuple[int, ...]
    critic: list[Tensor]
    critic_target: list[Tensor]
    log_alpha: float

    @classmethod
    def of_member(cls, member: dict[str, Any], obs_dim: int, act_dim: int) -> SourceAgent:
        """From ``SACAgent.member(i)``."""
        critic = [t.detach().clone() for t in member["critic"]]
        hidden = tuple(int(w.shape[-1]) for w in critic[0:-2:2])
        return cls(obs_dim, act_dim, hidden, critic,
                   [t.detach().clone() for t in member["critic_target"]],
                   float(member["log_alpha"]))  # fmt: skip

    def fits(self, obs_dim: int, act_dim: int, hidden_sizes: tuple[int, ...]) -> bool:
        """Whether these critics have the shapes of a target agent's."""
        return (self.obs_dim, self.act_dim, self.hidden_sizes) == (
            obs_dim, act_dim, tuple(hidden_sizes)
        )  # fmt: skip

    def save(self, directory: str | Path) -> Path:
        """Write ``q_critics.pt`` and ``q_critics.json`` into ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        torch.save({"critic": self.critic, "critic_target": self.critic_target},
                   directory / f"{Q_CRITICS}.pt")  # fmt: skip
        meta = {
            "format": FORMAT,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "hidden_sizes": list(self.hidden_sizes),
            "log_alpha": self.log_alpha,
        }
        (directory / f"{Q_CRITICS}.json").write_text(json.dumps(meta, indent=2))
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> SourceAgent:
        """Read what :meth:`save` wrote."""
        directory = Path(directory)
        meta = json.loads((directory / f"{Q_CRITICS}.json").read_text())
        if meta.get("format") != FORMAT:
            raise ValueError(f"{directory}: q_critics format {meta.get('format')!r} is unknown")
        tensors = torch.load(directory / f"{Q_CRITICS}.pt", weights_only=True)
        return cls(int(meta["obs_dim"]), int(meta["act_dim"]), tuple(meta["hidden_sizes"]),
                   list(tensors["critic"]), list(tensors["critic_target"]),
                   float(meta["log_alpha"]))  # fmt: skip

    @staticmethod
    def exists(directory: str | Path) -> bool:
        """Whether ``directory`` holds saved critics."""
        return (Path(directory) / f"{Q_CRITICS}.json").exists()


def from_checkpoint(checkpoint: str | Path, seed_index: int) -> SourceAgent:
    """A seed's critics read from a trainer checkpoint (``workers.core.sac.checkpoint``).

    For runs written before their seed folders kept ``q_critics.*``: their final checkpoint
    holds the same tensors.
    """
    tensors = torch.load(Path(checkpoint) / "tensors.pt", weights_only=True)
    agent = tensors["agent"]
    rows = slice(2 * seed_index, 2 * seed_index + 2)
    member = {
        "critic": [p[rows] for p in agent["critic"]],
        "critic_target": [p[rows] for p in agent["critic_target"]],
        "log_alpha": float(agent["log_alpha"][seed_index]),
    }
    actor_in = int(agent["actor"][0].shape[1])
    actor_out = int(agent["actor"][-1].shape[-1])
    return SourceAgent.of_member(member, actor_in, actor_out // 2)
