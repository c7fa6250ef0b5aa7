"""FusedAdam keeps ``torch.optim.Adam``'s maths, and its state round-trips."""

import torch

from workers.core.nn.optim import FusedAdam


def _grads(step: int, shapes: list[tuple[int, ...]]) -> list[torch.Tensor]:
    gen = torch.Generator().manual_seed(100 + step)
    return [torch.randn(s, generator=gen) for s in shapes]


def test_matches_torch_adam_step_by_step() -> None:
    gen = torch.Generator().manual_seed(0)
    shapes = [(3, 4), (4,)]
    mine = [torch.randn(s, generator=gen) for s in shapes]
    theirs = [p.clone().requires_grad_(True) for p in mine]
    fused, reference = FusedAdam(mine, lr=0.05), torch.optim.Adam(theirs, lr=0.05)
    for step in range(5):
        grads = _grads(step, shapes)
        fused.step(grads)
        for p, g in zip(theirs, grads, strict=True):
            p.grad = g.clone()
        reference.step()
        for a, b in zip(mine, theirs, strict=True):
            torch.testing.assert_close(a, b.detach(), rtol=1e-6, atol=1e-7)
    assert fused.step_count.item() == 5.0


def test_state_dict_resumes_the_same_trajectory() -> None:
    start = torch.linspace(-1.0, 1.0, 6)
    a, b = start.clone(), start.clone()
    opt_a, opt_b = FusedAdam([a], lr=0.1), FusedAdam([b], lr=0.1)
    for step in range(3):
        opt_a.step(_grads(step, [(6,)]))
    state = opt_a.state_dict()
    opt_b.load_state_dict(state)
    b.copy_(a)
    opt_a.step(_grads(3, [(6,)]))
    opt_b.step(_grads(3, [(6,)]))
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert state["step"].item() == 3.0  # a copy: later steps do not change it
    assert not torch.equal(a, start)
