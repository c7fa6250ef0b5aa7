import numpy as np

from workers.core.envs import Bounds, bounds_from

DATA = np.array([[0.5, -4.0, 10.0], [1.5, 2.0, 30.0], [1.0, 6.0, 20.0]])


def test_space_where_finite_data_where_not():
    low = np.array([-1.0, -np.inf, 0.0])
    high = np.array([2.0, np.inf, np.inf])
    b = bounds_from(low, high, DATA)
    np.testing.assert_array_equal(b.low, [-1.0, -4.0, 10.0])
    np.testing.assert_array_equal(b.high, [2.0, 6.0, 30.0])
    assert b.source == ("space", "data", "data")


def test_float32_max_counts_as_infinite():
    big = float(np.finfo(np.float32).max)
    assert big > 3.4e38
    low = np.array([-big, -3.4e38, -1.0], dtype=np.float32)
    high = np.array([big, 3.4e38, 1.0], dtype=np.float32)
    b = bounds_from(low, high, DATA)
    np.testing.assert_array_equal(b.low, [0.5, -4.0, -1.0])
    np.testing.assert_array_equal(b.high, [1.5, 6.0, 1.0])
    assert b.source == ("data", "data", "space")


def test_all_finite_space_ignores_data():
    b = bounds_from(np.full(3, -100.0), np.full(3, 100.0), DATA)
    np.testing.assert_array_equal(b.low, [-100.0] * 3)
    np.testing.assert_array_equal(b.high, [100.0] * 3)
    assert b.source == ("space",) * 3


def test_rewards_use_the_data():
    rewards = np.array([1.0, -2.0, 3.5, 0.0])
    b = bounds_from(None, None, rewards)
    np.testing.assert_array_equal(b.low, [-2.0])
    np.testing.assert_array_equal(b.high, [3.5])
    assert b.source == ("data",)
    np.testing.assert_allclose(
        b.normalise(rewards.reshape(-1, 1)).ravel(), [3 / 5.5, 0.0, 1.0, 2 / 5.5], rtol=1e-6
    )


def test_normalise_maps_to_unit_interval_and_denormalise_inverts():
    b = bounds_from(None, None, DATA)
    z = b.normalise(DATA)
    assert z.dtype == np.float32
    np.testing.assert_allclose(z, [[0.0, 0.0, 0.0], [1.0, 0.6, 1.0], [0.5, 1.0, 0.5]], atol=1e-7)
    assert z.min() >= 0.0 and z.max() <= 1.0
    np.testing.assert_allclose(b.denormalise(z), DATA, rtol=1e-6)


def test_normalise_uses_space_bounds():
    b = Bounds(np.array([-2.0, 0.0]), np.array([2.0, 10.0]), ("space", "space"))
    np.testing.assert_allclose(b.normalise(np.array([0.0, 2.5])), [0.5, 0.25])
    np.testing.assert_allclose(b.normalise(np.array([[-2.0, 10.0]])), [[0.0, 1.0]])
    np.testing.assert_allclose(b.denormalise(np.array([0.75, 0.1])), [1.0, 1.0])


def test_constant_variable_does_not_divide_by_zero():
    data = np.array([[3.0, 1.0], [3.0, 2.0]])
    b = bounds_from(None, None, data)
    with np.errstate(all="raise"):
        z = b.normalise(data)
        back = b.denormalise(z)
    assert np.all(np.isfinite(z))
    np.testing.assert_array_equal(z, [[0.0, 0.0], [0.0, 1.0]])
    np.testing.assert_array_equal(back, data)


def test_empty_data_falls_back_to_unit_bounds():
    b = bounds_from(np.array([-1.0, -np.inf]), np.array([1.0, np.inf]), np.zeros((0, 2)))
    np.testing.assert_array_equal(b.low, [-1.0, 0.0])
    np.testing.assert_array_equal(b.high, [1.0, 1.0])
    assert b.source == ("space", "data")
    r = bounds_from(None, None, np.zeros(0))
    np.testing.assert_array_equal(r.low, [0.0])
    np.testing.assert_array_equal(r.high, [1.0])
