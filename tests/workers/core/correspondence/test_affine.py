import numpy as np

from workers.core.correspondence.affine import AffineMap


def test_an_affine_map_and_its_least_squares_inverse(tmp_path) -> None:
    rng = np.random.default_rng(0)
    mapping = AffineMap(rng.normal(size=(3, 5)), rng.normal(size=3))
    x = rng.normal(size=(7, 3))
    y = mapping.x_to_y(x)
    np.testing.assert_allclose(mapping.y_to_x(y), x, atol=1e-5)  # onto: x recovered
    assert mapping.to("cpu") is mapping
    mapping.save(tmp_path, "states")
    loaded = AffineMap.load(tmp_path, "states")
    np.testing.assert_array_equal(loaded.matrix, mapping.matrix)
    np.testing.assert_array_equal(loaded.y_to_x(y), mapping.y_to_x(y))


def test_the_identity() -> None:
    points = np.random.default_rng(1).random((4, 2))
    identity = AffineMap.identity(2)
    np.testing.assert_allclose(identity.y_to_x(points), points, atol=1e-7)
    np.testing.assert_allclose(identity.x_to_y(points), points, atol=1e-7)
