import numpy as np

from tests.workers.core.correspondence.conftest import TwinData
from workers.core.correspondence.affine import AffineMap
from workers.core.correspondence.dynamics_error import dynamics_error, model_floor


def test_a_map_that_moves_nothing_is_collapsed(pendulum_twins: TwinData) -> None:
    source, models = pendulum_twins.source, pendulum_twins.models
    constant = AffineMap(np.zeros((4, 4)), np.full(4, 0.5))
    error = dynamics_error(source, constant, AffineMap.identity(1), models)
    assert error.collapsed and error.to_dict()["ratio"] is None


def test_the_right_map_is_near_the_floor_and_a_wrong_one_is_not(pendulum_twins: TwinData) -> None:
    source, models = pendulum_twins.source, pendulum_twins.models
    floor = model_floor(source, models)
    own = dynamics_error(source, AffineMap.identity(4), AffineMap.identity(1), models)
    assert own.ratio == floor.ratio and own.ratio < 0.2 and own.n_rows == len(source)
    swapped = AffineMap(np.eye(4)[[2, 3, 0, 1]], np.zeros(4))  # positions ↔ velocities
    wrong = dynamics_error(source, swapped, AffineMap.identity(1), models)
    assert wrong.ratio > 5 * own.ratio
    rows = np.arange(100)
    assert dynamics_error(source, swapped, AffineMap.identity(1), models, rows).n_rows == 100
