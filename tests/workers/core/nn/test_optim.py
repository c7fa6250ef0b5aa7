"""FusedAdam keeps ``torch.optim.Adam``'s maths, and its state round-trips."""

import pytest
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


def test_groups_update_each_slice_as_a_parameter_alone() -> None:
    # 12 elements are all the kernel's scalar tail; 24 are all vectorised. Without groups,
    # element 11 of this 24-element trajectory leaves the 12-element one at step 47 on the
    # project's machines (AVX2): the kernel, not the maths, makes the difference.
    gen = torch.Generator().manual_seed(0)
    both = torch.randn(24, generator=gen).view(2, 12)
    alone = [both[0].clone(), both[1].clone()]
    grouped = FusedAdam([both], lr=1e-3, groups=2)
    separate = [FusedAdam([p], lr=1e-3) for p in alone]
    for _ in range(200):
        grad = torch.randn(24, generator=gen).view(2, 12)
        grouped.step([grad])
        for i, opt in enumerate(separate):
            opt.step([grad[i].clone()])
    assert torch.equal(both[0], alone[0]) and torch.equal(both[1], alone[1])
    state = grouped.state_dict()  # the whole moments, not the group views
    assert isinstance(state["exp_avgs"], list) and state["exp_avgs"][0].shape == (2, 12)


def test_groups_must_split_every_parameter_evenly() -> None:
    with pytest.raises(ValueError, match="do not split into 2 groups"):
        FusedAdam([torch.zeros(3, 4)], lr=0.1, groups=2)
    with pytest.raises(ValueError, match="do not split"):
        FusedAdam([torch.zeros(())], lr=0.1, groups=2)
