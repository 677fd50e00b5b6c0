import numpy as np
import pytest

from addon.core.geometry_image import bake_geometry_image
from addon.core.octahedral import pixel_square_coordinates, square_to_sphere
from addon.core.remesh import grid_topology, remesh
from addon.core.validate import validate_mesh
from tests import shapes


@pytest.mark.parametrize("size", [3, 5, 17, 129, 513])
def test_glued_grid_is_closed_genus0_and_outward(size):
    V, F = remesh(square_to_sphere(pixel_square_coordinates(size)), size)
    assert len(V) == size * size - 2 * size + 3 and len(F) == 2 * (size - 1) ** 2
    report = validate_mesh(V, F)
    assert report.accepted, report.reason
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    assert (np.einsum("ij,ij->i", a, np.cross(b, c)) > 0).all()


def test_size_3_is_the_octahedron():
    pixel_vertex, F = grid_topology(3)
    assert len(np.unique(pixel_vertex)) == 6 and len(F) == 8
    assert len({pixel_vertex[i] for i in (0, 2, 6, 8)}) == 1  # four corners, one south pole


def test_remesh_of_a_baked_ellipsoid_is_valid():
    V, F = shapes.icosphere(3)
    V = V * np.array([2.0, 1.0, 0.5])
    image = bake_geometry_image(V, F, V / np.linalg.norm(V, axis=1, keepdims=True), 65)
    R, RF = remesh(image.positions, 65)
    assert validate_mesh(R, RF).accepted
