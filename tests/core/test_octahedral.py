import numpy as np
import pytest

from addon.core.octahedral import check_image_size, pixel_square_coordinates, sphere_to_square, square_to_sphere


def random_unit(k, seed=0):
    P = np.random.default_rng(seed).normal(size=(k, 3))
    return P / np.linalg.norm(P, axis=1, keepdims=True)


def test_round_trip_sphere_square_sphere():
    P = random_unit(5000)
    assert np.allclose(square_to_sphere(sphere_to_square(P)), P, atol=1e-12)


def test_hand_checked_points():
    P = np.array([[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, -1, 0], [1, 1, 0]], dtype=float)
    UV = sphere_to_square(P / np.linalg.norm(P, axis=1, keepdims=True))
    # north pole at the centre, south pole at a corner (s(0) = +1, never np.sign's 0)
    assert np.allclose(UV, [[0, 0], [1, 1], [1, 0], [0, -1], [0.5, 0.5]])


def test_square_border_is_mirror_symmetric_about_each_side_midpoint():
    t = np.linspace(0, 1, 101)
    for side in ([1.0, 0.0], [0.0, 1.0]):
        a = np.outer(t, [1 - side[0], 1 - side[1]]) + side          # e.g. (1, t)
        b = a * np.array([1, 1]) - 2 * np.outer(t, [1 - side[0], 1 - side[1]])  # (1, -t)
        assert np.allclose(square_to_sphere(a), square_to_sphere(b), atol=1e-12)


def test_pixel_grid_convention():
    UV = pixel_square_coordinates(5).reshape(5, 5, 2)
    assert np.allclose(UV[0, 0], [-1, -1]) and np.allclose(UV[0, 4], [1, -1]) and np.allclose(UV[4, 0], [-1, 1])


@pytest.mark.parametrize("size", [2, 4, 100, 256, 8193])
def test_bad_sizes_are_refused(size):
    with pytest.raises(ValueError, match="2\\^k \\+ 1"):
        check_image_size(size)
