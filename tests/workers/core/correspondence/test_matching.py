import numpy as np

from tests.workers.core.correspondence.conftest import TwinData
from workers.core.correspondence.matching import (
    fit_linear_dynamics,
    match_states,
    matched_maps,
    relative_signs,
)
from workers.core.envs.twins import twin_transform

TWINS = "workers.core.envs.twins"


def test_linear_dynamics_fit_the_data(pendulum_twins: TwinData) -> None:
    data = pendulum_twins.source
    fit = fit_linear_dynamics(data)
    predicted = data.obs @ fit.A.T + data.actions @ fit.B.T + fit.c
    residual = np.mean((predicted - data.next_obs) ** 2)
    assert residual < 0.2 * np.mean((data.obs - data.next_obs) ** 2)  # beats "nothing moves"
    assert fit.A.shape == (4, 4) and fit.B.shape == (4, 1)


def test_the_shuffled_twins_variables_are_matched_with_their_signs(
    pendulum_twins: TwinData,
) -> None:
    transform = twin_transform(f"{TWINS}:InvertedPendulum-shuffled-v0")
    truth = np.argmax(np.abs(transform.obs_matrix), axis=0)  # source variable → twin variable
    true_signs = np.sign(transform.obs_matrix[truth, np.arange(4)])
    lx = fit_linear_dynamics(pendulum_twins.source)
    ly = fit_linear_dynamics(pendulum_twins.targets["shuffled"])
    order = match_states(lx, ly)
    np.testing.assert_array_equal(order, truth)
    relative = relative_signs(order, lx, ly) * true_signs
    assert np.all(relative == relative[0])  # right up to one flip of them all


def test_padded_noise_is_left_unmatched(pendulum_twins: TwinData) -> None:
    states, actions = matched_maps(pendulum_twins.source, pendulum_twins.targets["padded"])
    assert states.matrix.shape == (4, 6) and actions.matrix.shape == (1, 1)
    np.testing.assert_array_equal(states.matrix[:, 4:], 0.0)  # the noise feeds nothing


def test_episode_starts_are_the_breaks_in_continuity(pendulum_twins: TwinData) -> None:
    from workers.core.correspondence.matching import episode_starts

    data = pendulum_twins.source
    starts = episode_starts(data)
    assert 2 <= len(starts) < len(data) and np.array_equal(starts[0], data.obs[0])
    continuing = np.all(data.obs[1:] == data.next_obs[:-1], axis=1)
    assert len(starts) == 1 + int((~continuing).sum())


def test_a_duplicated_actuator_receives_the_mean_of_its_two_inputs(
    pendulum_twins: TwinData,
) -> None:
    _, actions = matched_maps(pendulum_twins.source, pendulum_twins.targets["duplicated"])
    assert actions.matrix.shape == (1, 2)
    np.testing.assert_allclose(np.abs(actions.matrix), 0.5)  # as the twin averages them
    both = np.array([[0.8, 0.8]]) if actions.matrix[0, 0] > 0 else np.array([[0.2, 0.2]])
    np.testing.assert_allclose(actions.y_to_x(both), [[0.8]], atol=1e-6)
    np.testing.assert_allclose(actions.x_to_y(actions.y_to_x(both)), both, atol=1e-6)
