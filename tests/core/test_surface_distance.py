import numpy as np

from addon.core.surface_distance import closest_points_on_triangles, point_to_surface, sample_surface, surface_error
from tests import shapes


def test_closest_point_regions_hand_checked():
    A, B, C = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    cases = {(0.2, 0.2, 1.0): (0.2, 0.2, 0), (-1, -1, 0): (0, 0, 0), (2, -0.5, 0): (1, 0, 0),
             (0.5, -1, 0): (0.5, 0, 0), (-1, 0.5, 3): (0, 0.5, 0), (1, 1, 0): (0.5, 0.5, 0), (-0.5, 3, 0): (0, 1, 0)}
    for p, expected in cases.items():
        assert np.allclose(closest_points_on_triangles(np.array([p], float), A, B, C), [expected]), p


def test_samples_lie_on_the_surface_and_distance_to_itself_is_zero():
    V, F = shapes.icosphere(2)
    P = sample_surface(V, F, 2000)
    assert np.allclose(point_to_surface(P, V, F), 0, atol=1e-12)


def test_offset_sphere_distance():
    V, F = shapes.icosphere(3)
    error = surface_error(V, F, 1.01 * V, F, samples=5000)
    d = 2.0 * np.sqrt(3) * np.abs(V).max()  # bbox diagonal of the unit sphere
    assert 0.008 / d < error["rms_over_d"] < 0.0125 / d
    assert error["hausdorff_over_d"] >= error["rms_over_d"]


def test_degenerate_triangles_fall_back_to_their_nearest_corner():
    A = np.array([[0.0, 0, 0]])
    P = np.array([[2.0, 0.5, 0]])
    result = closest_points_on_triangles(P, A, A.copy(), np.array([[1.0, 0, 0]]))
    assert np.isfinite(result).all()
    flat = closest_points_on_triangles(P, A, A.copy(), A.copy())
    assert np.allclose(flat, A)
