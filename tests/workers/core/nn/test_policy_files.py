"""Stored policy files: a state_dict and its JSON, stacked members copied out, numpy acting."""

import json

import numpy as np
import torch
from torch import nn

from workers.core.nn.policy_files import act_numpy, copy_member, read_policy, write_policy


def _net() -> nn.Sequential:
    return nn.Sequential(nn.Linear(3, 4), nn.ReLU(), nn.Linear(4, 2))


def test_a_member_of_stacked_parameters_acts_as_its_own_network() -> None:
    generator = torch.Generator().manual_seed(0)
    shapes = [(3, 4), (1, 4), (4, 2), (1, 2)]
    stacked = [torch.randn((5, *shape), generator=generator) for shape in shapes]
    net, x = _net(), torch.randn(6, 3, generator=generator)
    copy_member(net, stacked, 3)
    expected = torch.relu(x @ stacked[0][3] + stacked[1][3]) @ stacked[2][3] + stacked[3][3]
    assert torch.allclose(net(x), expected, atol=1e-6)
    one = act_numpy(net, x[0].numpy())
    assert one.shape == (2,) and one.dtype == np.float32
    assert np.allclose(act_numpy(net, x.numpy())[0], one)


def test_a_policy_written_is_read_back_with_tuples_and_without_its_kind(tmp_path) -> None:
    net = _net()
    meta = {"kind": "sac", "hidden_sizes": [4], "action_low": [-1, -1], "action_high": [1, 1]}
    folder = write_policy(net, meta, tmp_path / "policy")
    assert json.loads((folder / "policy.json").read_text()) == meta
    values, state = read_policy(folder)
    assert values == {"hidden_sizes": (4,), "action_low": (-1, -1), "action_high": (1, 1)}
    rebuilt = _net()
    rebuilt.load_state_dict(state)
    x = torch.ones(1, 3)
    assert torch.equal(rebuilt(x), net(x))
