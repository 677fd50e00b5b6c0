import numpy as np

from addon.core.close_holes import close_holes
from addon.core.topology import edge_table
from tests import shapes


def test_closing_restores_a_closed_consistently_oriented_surface():
    V, F = shapes.icosphere(2)
    _, open_F = shapes.remove_faces(V, F, [0, 1, 2])  # three adjacent faces: one loop
    V2, F2 = close_holes(V, open_F)
    table = edge_table(F2)
    assert (table.counts == 2).all() and table.directed_dupes == 0
    assert len(V2) == len(V) + 1
    assert np.array_equal(V2[:len(V)], V)


def test_closing_a_closed_mesh_changes_nothing():
    V, F = shapes.octahedron()
    V2, F2 = close_holes(V, F)
    assert np.array_equal(V2, V) and np.array_equal(F2, F)


def test_fan_centre_is_loop_centroid():
    V, F = shapes.octahedron()
    _, open_F = shapes.remove_faces(V, F, [0])
    V2, _ = close_holes(V, open_F)
    assert np.allclose(V2[-1], V[F[0]].mean(axis=0))
