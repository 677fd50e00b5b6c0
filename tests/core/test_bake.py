import numpy as np
import pytest

from addon.core.bake import bake_matrix, locate, readback_matrix
from addon.core.metrics import vertex_errors
from addon.core.octahedral import pixel_square_coordinates, square_to_sphere
from tests import shapes


def test_every_pixel_lands_in_exactly_one_triangle_even_on_edges_and_seams():
    V, F = shapes.octahedron()  # its edges lie exactly on the octahedral seams and pixel rows
    B = bake_matrix(V, F, 33)
    assert B.shape == (33 * 33, 6)
    assert np.allclose(np.asarray(B.sum(axis=1)).ravel(), 1.0)
    assert (B.data >= 0).all()
    assert (np.diff(B.indptr) <= 3).all()


def test_bake_of_sphere_positions_lies_on_the_chord_triangles():
    V, F = shapes.icosphere(3)
    Q = square_to_sphere(pixel_square_coordinates(65))
    tri, w = locate(V, F, Q)
    points = np.einsum("kc,kcd->kd", w, V[F[tri]])
    # central projection: the baked point is the pixel direction scaled onto the flat triangle
    assert np.allclose(points / np.linalg.norm(points, axis=1, keepdims=True), Q, atol=1e-9)


def test_readback_is_exact_for_vertices_on_pixel_centres():
    V, F = shapes.octahedron()
    R = readback_matrix(V, 5)
    image = np.random.default_rng(1).normal(size=(25, 3))
    # octahedron vertices unfold to pixels (2,2), (2,4), (2,0), (4,2), (0,2) and a corner
    picked = R @ image
    assert np.allclose(np.asarray(R.sum(axis=1)).ravel(), 1.0)
    assert np.allclose(picked[4], image[2 * 5 + 2])


def test_round_trip_improves_with_resolution():
    V, F = shapes.icosphere(3)
    V = V * np.array([1.0, 0.8, 0.6])  # an ellipsoid, parameterized by its own sphere
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    psnr = [vertex_errors(V, readback_matrix(S, n) @ (bake_matrix(S, F, n) @ V))["psnr"] for n in (33, 65, 129)]
    assert psnr[0] < psnr[1] < psnr[2]
    assert psnr[2] > 45


@pytest.mark.parametrize("size", [64, 1])
def test_bad_size(size):
    V, F = shapes.octahedron()
    with pytest.raises(ValueError):
        bake_matrix(V, F, size)
