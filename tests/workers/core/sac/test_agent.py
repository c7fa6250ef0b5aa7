import numpy as np
import pytest
import torch

from workers.core.nn.optim import FusedAdam
from workers.core.sac.agent import SACAgent, critic_values, polyak_update, soft_bellman_target
from workers.core.sac.buffer import BatchedReplayBuffer, ReplayBatch
from workers.core.sac.config import SACConfig
from workers.core.sac.randomness import UpdateDraws, UpdateRandomness


def test_terminated_stops_bootstrap_and_truncated_does_not() -> None:
    rewards = torch.tensor([[1.0, 1.0]])
    next_q = torch.tensor([[10.0, 10.0]])
    next_log_prob = torch.tensor([[-2.0, -2.0]])
    alpha = torch.tensor([0.5])
    # Column 0: terminated; column 1: truncated only (terminated = 0), so it bootstraps.
    terminated = torch.tensor([[1.0, 0.0]])
    y = soft_bellman_target(rewards, terminated, next_q, next_log_prob, alpha, gamma=0.9)
    # 1 + 0.9 * (10 - 0.5 * -2) = 1 + 0.9 * 11 = 10.9
    torch.testing.assert_close(y, torch.tensor([[1.0, 10.9]]))


def test_buffer_keeps_terminated_and_truncated_apart() -> None:
    buffer = BatchedReplayBuffer(1, 8, obs_dim=2, act_dim=1)
    for term, trunc in [(True, False), (False, True), (False, False)]:
        buffer.add(
            np.zeros((1, 2)),
            np.zeros((1, 1)),
            np.ones(1),
            np.ones((1, 2)),
            np.array([term]),
            np.array([trunc]),
        )
    batch = buffer.sample(torch.tensor([[0, 1, 2]]))
    assert batch.terminated.tolist() == [[1.0, 0.0, 0.0]]
    rows = buffer.chronological(0)
    assert rows[:, buffer.trunc_col].tolist() == [0.0, 1.0, 0.0]


def test_fused_adam_matches_torch_adam() -> None:
    torch.manual_seed(0)
    a = torch.randn(5, 3)
    b = a.clone().requires_grad_(True)
    ours = FusedAdam([a], lr=0.01)
    reference = torch.optim.Adam([b], lr=0.01)
    for _ in range(20):
        grad = torch.randn(5, 3)
        ours.step([grad])
        b.grad = grad.clone()
        reference.step()
    torch.testing.assert_close(a, b.detach())


def test_polyak_update_moves_target_by_tau() -> None:
    online = [torch.ones(2, 2)]
    target = [torch.zeros(2, 2)]
    polyak_update(online, target, tau=0.1)
    torch.testing.assert_close(target[0], torch.full((2, 2), 0.1))


def test_critic_values_stack_twins_seed_major() -> None:
    agent = SACAgent(3, 2, seeds=[0, 1], config=SACConfig())
    obs, actions = torch.randn(2, 4, 3), torch.rand(2, 4, 2)
    q = critic_values(agent.critic, obs, actions)
    assert q.shape == (2, 2, 4)
    # Seed 1's second critic is member 3.
    x = torch.cat([obs[1], actions[1]], -1)
    h = x
    for i in range(0, len(agent.critic), 2):
        h = h @ agent.critic[i][3] + agent.critic[i + 1][3]
        if i < len(agent.critic) - 2:
            h = torch.relu(h)
    torch.testing.assert_close(q[1, 1], h[:, 0])


@pytest.mark.parametrize("seeds", [[3], [3, 7, 11]])
def test_update_changes_every_network_and_temperature(seeds: list[int]) -> None:
    agent = SACAgent(4, 2, seeds, SACConfig())
    buffer = BatchedReplayBuffer(len(seeds), 100, 4, 2)
    rng = np.random.default_rng(0)
    for _ in range(100):
        buffer.add(
            rng.normal(size=(len(seeds), 4)),
            rng.uniform(-1, 1, (len(seeds), 2)),
            rng.normal(size=len(seeds)),
            rng.normal(size=(len(seeds), 4)),
            np.zeros(len(seeds), bool),
            np.zeros(len(seeds), bool),
        )
    before = agent.state_dict()
    randomness = UpdateRandomness(seeds, 64, 2, 4)
    draws = randomness.draw(buffer.size)
    stats = agent.update(buffer.sample(draws.indices), draws)
    after = agent.state_dict()
    for key in ("actor", "critic", "critic_target"):
        for p, q in zip(before[key], after[key], strict=True):
            assert not torch.equal(p, q), key
    assert not torch.equal(before["log_alpha"], after["log_alpha"])
    assert stats.critic_loss.shape == (len(seeds),)
    assert torch.isfinite(stats.actor_loss).all()


def test_groups_train_each_group_bit_for_bit_as_an_agent_of_it_alone() -> None:
    # Without groups, seed 0 of the six leaves the three-seed agent at update 17 here: Adam's
    # kernel rounds the critics' output biases (6 elements against 12) differently.
    torch.set_num_threads(1)
    config, obs_dim, act_dim = SACConfig(), 11, 3
    batch = config.batch_size
    stacked = SACAgent(obs_dim, act_dim, list(range(6)), config, groups=2)
    alone = [
        SACAgent(obs_dim, act_dim, [0, 1, 2], config),
        SACAgent(obs_dim, act_dim, [3, 4, 5], config),
    ]
    gen = torch.Generator().manual_seed(1)
    for _ in range(40):
        obs = torch.randn(6, batch, obs_dim, generator=gen)
        actions = torch.rand(6, batch, act_dim, generator=gen) * 2 - 1
        rewards = torch.randn(6, batch, generator=gen)
        next_obs = torch.randn(6, batch, obs_dim, generator=gen)
        terminated = (torch.rand(6, batch, generator=gen) < 0.05).float()
        noise = torch.randn(6, 2, batch, act_dim, generator=gen)
        indices = torch.zeros(6, batch, dtype=torch.int64)
        for agent, part in (
            (stacked, slice(0, 6)),
            (alone[0], slice(0, 3)),
            (alone[1], slice(3, 6)),
        ):
            rows = ReplayBatch(
                obs[part], actions[part], rewards[part], next_obs[part], terminated[part]
            )
            agent.update(rows, UpdateDraws(indices[part], noise[part], 0.5 * noise[part].square()))
    for g, agent in enumerate(alone):
        for key, members in (
            ("actor", slice(3 * g, 3 * g + 3)),
            ("critic", slice(6 * g, 6 * g + 6)),
        ):
            for mine, theirs in zip(getattr(stacked, key), getattr(agent, key), strict=True):
                assert torch.equal(mine[members], theirs), (key, g)
        assert torch.equal(stacked.log_alpha[3 * g : 3 * g + 3], agent.log_alpha)


def test_groups_must_split_the_seeds_evenly() -> None:
    with pytest.raises(ValueError, match="5 seeds do not split into 2 equal groups"):
        SACAgent(3, 2, list(range(5)), SACConfig(), groups=2)
