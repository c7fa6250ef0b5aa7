import numpy as np

from tests.workers.core.correspondence.conftest import TwinData
from workers.core.correspondence.kinematics import (
    KinematicPair,
    keep_pairs_together,
    kinematic_pairs,
)
from workers.core.envs.twins import twin_transform


def test_the_pendulums_positions_pair_with_their_velocities(pendulum_twins: TwinData) -> None:
    # InvertedPendulum observes (cart position, pole angle, cart velocity, angular velocity)
    pairs = kinematic_pairs(pendulum_twins.source)
    found = {(p.position, p.velocity) for p in pairs}
    assert (0, 2) in found and found <= {(0, 2), (1, 3)}  # the pole's is near the threshold
    assert all(p.sign == 1.0 for p in pairs)


def test_a_shuffled_twins_pairs_are_the_stock_pairs_moved(pendulum_twins: TwinData) -> None:
    transform = twin_transform("workers.core.envs.twins:InvertedPendulum-shuffled-v0")
    twin_of_stock = np.argmax(np.abs(transform.obs_matrix), axis=0)  # stock i -> twin index
    pairs = kinematic_pairs(pendulum_twins.targets["shuffled"])
    expected = {
        (int(twin_of_stock[0]), int(twin_of_stock[2])),
        (int(twin_of_stock[1]), int(twin_of_stock[3])),
    }
    found = {(p.position, p.velocity) for p in pairs}
    assert found and found <= expected
    for p in pairs:
        stock = int(np.flatnonzero(twin_of_stock == p.position)[0])
        velocity = stock + 2
        relative = np.sign(
            transform.obs_matrix[p.position, stock] * transform.obs_matrix[p.velocity, velocity]
        )
        assert p.sign == relative


def test_a_partner_is_moved_next_to_its_matched_member() -> None:
    source = [KinematicPair(0, 2, 1.0), KinematicPair(1, 3, 1.0)]
    target = [KinematicPair(3, 0, -1.0), KinematicPair(1, 2, 1.0)]
    # source 0 matched to target 3 (a position whose velocity is target 0), but source 2 to 1
    order, signs = keep_pairs_together(
        np.array([3, 2, 1, 0]), np.array([1.0, 1.0, 1.0, 1.0]), source, target
    )
    assert order.tolist() == [3, 1, 0, 2]  # source 2 takes target 0; the pair (1, 3) the other
    assert signs[2] == -1.0  # σ_v = σ_p · sign_X · sign_Y = 1 · 1 · -1
    assert sorted(order.tolist()) == [0, 1, 2, 3]
