"""Adam as one fused kernel call, without ``torch.optim``'s per-step Python overhead.

``torch.optim.Adam(fused=True)`` spends ~100 µs of Python around a ~25 µs kernel on small
networks; SAC steps three optimisers per env step. This class keeps Adam's exact maths
(Kingma & Ba 2015, PyTorch's defaults: β = (0.9, 0.999), ε = 1e-8, no weight decay) and takes
the gradients as an argument, so no ``zero_grad`` is needed either.

The kernel vectorises each tensor from its first element and finishes its last few elements
with scalar code, which now and then rounds differently. Which elements of a stacked member
fall in that tail depends on how many members are stacked beside it, so a member's update is
bit-for-bit its own only up to that tail. ``groups`` hands the kernel each of G equal slices
of the member axis as a tensor of its own: a group's update is then exactly that of a stack of
only that group (``tests/workers/core/sac/test_agent.py`` pins it for SAC). A parameter whose
slices hold a multiple of :data:`WHOLE_VECTORS` elements stays whole: every slice then starts
on a vector boundary and has no tail, so splitting it would change nothing but add a tensor to
the kernel's loop (most of a network's weights; its small output biases are split).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

WHOLE_VECTORS = 64
"""Elements that fill whole vectors on every CPU torch vectorises for (AVX2: 8 float32,
AVX-512: 16, unrolled up to 4 times)."""


class FusedAdam:
    """Adam over a fixed list of parameters, updated in place.

    Args:
        params: The tensors to update (leaves; their storage is updated in place).
        lr: Learning rate.
        betas: Decay rates of the first and second moment estimates.
        eps: Denominator term.
        groups: Update each parameter as this many equal slices of its first (member) axis,
            each as if it were a parameter alone (see the module docstring); 1: whole.

    Raises:
        ValueError: a parameter's first axis does not split into ``groups`` equal slices.
    """

    def __init__(
        self,
        params: Sequence[Tensor],
        lr: float,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
        groups: int = 1,
    ) -> None:
        if groups < 1 or any(p.dim() == 0 or p.shape[0] % groups for p in params):
            shapes = [tuple(p.shape) for p in params]
            raise ValueError(f"parameters of shapes {shapes} do not split into {groups} groups")
        self.params = list(params)
        self.lr, self.betas, self.eps, self.groups = lr, betas, eps, groups
        self.exp_avgs = [torch.zeros_like(p, requires_grad=False) for p in self.params]
        self.exp_avg_sqs = [torch.zeros_like(p, requires_grad=False) for p in self.params]
        self.step_count = torch.zeros((), dtype=torch.float32, device=self.params[0].device)
        self._group_params = self._split(self.params)
        self._group_exp_avgs = self._split(self.exp_avgs)
        self._group_exp_avg_sqs = self._split(self.exp_avg_sqs)
        self._steps = [self.step_count] * len(self._group_params)  # one counter shared by all

    def _split(self, tensors: Sequence[Tensor]) -> list[Tensor]:
        """Each tensor as ``groups`` equal slices of its first axis, or whole (module doc)."""
        if self.groups == 1:
            return list(tensors)
        parts: list[Tensor] = []
        for t in tensors:
            whole = (t.numel() // self.groups) % WHOLE_VECTORS == 0
            parts += [t] if whole else list(t.chunk(self.groups))
        return parts

    def step(self, grads: Sequence[Tensor]) -> None:
        """One Adam step with ``grads`` (same order and shapes as the parameters)."""
        with torch.no_grad():
            self.step_count.add_(1.0)
            torch._fused_adam_(
                self._group_params,
                self._split(grads),
                self._group_exp_avgs,
                self._group_exp_avg_sqs,
                [],
                self._steps,
                lr=self.lr,
                beta1=self.betas[0],
                beta2=self.betas[1],
                weight_decay=0.0,
                eps=self.eps,
                amsgrad=False,
                maximize=False,
            )

    def state_dict(self) -> dict[str, Tensor | list[Tensor]]:
        """Moment estimates and step count (what a checkpoint saves)."""
        return {
            "exp_avgs": [t.clone() for t in self.exp_avgs],
            "exp_avg_sqs": [t.clone() for t in self.exp_avg_sqs],
            "step": self.step_count.clone(),
        }

    def load_state_dict(self, state: dict[str, Tensor | list[Tensor]]) -> None:
        """Restore in place what :meth:`state_dict` saved."""
        exp_avgs, exp_avg_sqs, step = state["exp_avgs"], state["exp_avg_sqs"], state["step"]
        assert isinstance(exp_avgs, list) and isinstance(exp_avg_sqs, list)
        assert isinstance(step, Tensor)
        with torch.no_grad():
            for mine, saved in zip(
                self.exp_avgs + self.exp_avg_sqs, exp_avgs + exp_avg_sqs, strict=True
            ):
                mine.copy_(saved)
            self.step_count.copy_(step)
