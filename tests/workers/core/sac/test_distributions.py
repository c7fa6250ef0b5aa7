import math

import torch

from workers.core.sac.distributions import squashed_gaussian


def test_log_prob_matches_numerical_change_of_variables() -> None:
    torch.manual_seed(0)
    mean = torch.randn(50, 3, dtype=torch.float64)
    log_std = torch.randn(50, 3, dtype=torch.float64).clamp(-2, 1)
    noise = torch.randn(50, 3, dtype=torch.float64)
    sample = squashed_gaussian(mean, log_std, noise)

    # Reference: log N(u; μ, σ) minus log |da/du| with the derivative taken numerically.
    u = mean + log_std.exp() * noise
    gauss = torch.distributions.Normal(mean, log_std.exp()).log_prob(u).sum(-1)
    h = 1e-6
    derivative = (torch.tanh(u + h) - torch.tanh(u - h)) / (2 * h)
    reference = gauss - derivative.log().sum(-1)

    torch.testing.assert_close(sample.log_prob, reference, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(sample.action, torch.tanh(u))


def test_log_prob_is_stable_where_tanh_saturates() -> None:
    mean = torch.tensor([[30.0, -30.0]])
    log_std = torch.zeros(1, 2)
    noise = torch.zeros(1, 2)
    sample = squashed_gaussian(mean, log_std, noise)
    assert torch.isfinite(sample.log_prob).all()
    # log(1 - tanh(30)^2) = 2 (log 2 - 30 - softplus(-60)) ~ 2 log 2 - 60 per dimension.
    expected = 2 * (-0.5 * math.log(2 * math.pi)) - 2 * (2 * math.log(2) - 60.0)
    assert abs(sample.log_prob.item() - expected) < 1e-3


def test_precomputed_half_noise_square_gives_same_result() -> None:
    torch.manual_seed(1)
    mean, log_std, noise = torch.randn(3, 4, 2).unbind(0)
    a = squashed_gaussian(mean, log_std, noise)
    b = squashed_gaussian(mean, log_std, noise, 0.5 * noise.square())
    torch.testing.assert_close(a.log_prob, b.log_prob)
