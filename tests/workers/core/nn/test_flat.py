"""FlatMLPSet: one flat buffer shared by the layers' leaves, its layout, init and state."""

import math

import numpy as np
import pytest
import torch

from workers.core.nn.flat import FlatMLPSet

SIZES = {"a": [3, 4, 2], "b": [2, 3]}


def _nets(seed: int = 0, sizes: dict[str, list[int]] = SIZES) -> FlatMLPSet:
    return FlatMLPSet(sizes, torch.Generator().manual_seed(seed))


def _numpy_forward(nets: FlatMLPSet, name: str, x: np.ndarray) -> np.ndarray:
    layers = nets.layers[name]
    for i, (w, b) in enumerate(layers):
        x = x @ w.detach().numpy().astype(np.float64) + b.detach().numpy()
        if i < len(layers) - 1:
            x = np.maximum(x, 0.0)
    return x


def test_layout_sizes_and_unit_ids() -> None:
    nets = _nets()
    assert nets.flat.numel() == (3 * 4 + 4) + (4 * 2 + 2) + (2 * 3 + 3)
    assert [tuple(p.shape) for p in nets.parameters] == [(3, 4), (4,), (4, 2), (2,), (2, 3), (3,)]
    want = [0, 1, 2, 3] * 3 + [4] * 4 + [5, 6] * 4 + [7] * 2 + [8, 9, 10] * 2 + [11] * 3
    assert nets.unit_ids.tolist() == want
    assert nets.n_units == 12


def test_leaves_share_storage_with_the_flat_buffer() -> None:
    nets = _nets()
    x = torch.rand(5, 3, generator=torch.Generator().manual_seed(1))
    before = nets.forward("a", x)
    np.testing.assert_allclose(before.detach().numpy(), _numpy_forward(nets, "a", x.numpy()), 1e-5)
    offset = 0
    for p in nets.parameters:
        assert p.is_leaf and p.requires_grad
        torch.testing.assert_close(p.detach().reshape(-1), nets.flat[offset : offset + p.numel()])
        offset += p.numel()
    with torch.no_grad():
        nets.flat.zero_()
        nets.flat[24:26] = torch.tensor([1.5, -2.0])  # the output bias of network "a"
    assert nets.forward("a", x).tolist() == [[1.5, -2.0]] * 5
    assert nets.forward("b", x[:, :2]).abs().sum().item() == 0.0


def test_forward_on_one_and_three_dimensional_inputs() -> None:
    nets = _nets()
    x = torch.rand(2, 5, 3, generator=torch.Generator().manual_seed(2))
    out = nets.forward("a", x)
    assert out.shape == (2, 5, 2)
    torch.testing.assert_close(out[1], nets.forward("a", x[1]))
    torch.testing.assert_close(nets.forward("a", x[0, 0]), nets.forward("a", x[0, :1])[0])


def test_flat_gradient_is_the_concatenated_leaf_gradients() -> None:
    nets = _nets()
    x = torch.rand(6, 3, generator=torch.Generator().manual_seed(3))
    loss = (nets.forward("a", x) ** 2).sum()  # network "b" is unused
    got = nets.flat_gradient(loss)
    assert got.shape == nets.flat.shape
    # Independent copies of the parameters, same maths: their gradients in the flat layout.
    copies = [p.detach().clone().requires_grad_(True) for p in nets.parameters]
    h = torch.relu(x @ copies[0] + copies[1])
    (((h @ copies[2] + copies[3]) ** 2).sum()).backward()
    want = torch.cat([c.grad.reshape(-1) for c in copies[:4]] + [torch.zeros(9)])
    torch.testing.assert_close(got, want)
    assert got[:26].abs().sum() > 0


def test_state_dict_round_trip() -> None:
    nets, other = _nets(0), _nets(1)
    x = torch.rand(4, 2, generator=torch.Generator().manual_seed(4))
    assert not torch.equal(nets.forward("b", x), other.forward("b", x))
    state = nets.state_dict()
    with torch.no_grad():
        nets.flat.add_(1.0)  # the saved state is a copy
    assert not torch.equal(state["flat"], nets.flat)
    other.load_state_dict(state)
    saved = state["flat"]
    torch.testing.assert_close(other.forward("b", x), x @ saved[26:32].view(2, 3) + saved[32:35])
    with pytest.raises(ValueError, match="saved parameters"):
        _nets(0, {"a": [3, 2]}).load_state_dict(state)


def test_initialisation_is_uniform_within_inverse_sqrt_fan_in() -> None:
    nets = _nets(0, {"wide": [400, 300, 200]})
    for weight, bias in nets.layers["wide"]:
        bound = 1.0 / math.sqrt(weight.shape[0])
        for p in (weight, bias):
            assert p.abs().max().item() <= bound
        assert weight.abs().max().item() > 0.99 * bound
        assert weight.std().item() == pytest.approx(bound / math.sqrt(3.0), rel=0.02)
        assert abs(weight.mean().item()) < 0.02 * bound
    same, different = _nets(0), _nets(1)
    assert torch.equal(_nets(0).flat, same.flat)
    assert not torch.equal(same.flat, different.flat)
