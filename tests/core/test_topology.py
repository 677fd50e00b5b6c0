import numpy as np

from addon.core import topology
from tests import shapes


def test_tetrahedron_edges_each_shared_by_two_faces():
    V, F = shapes.tetrahedron()
    table = topology.edge_table(F)
    assert len(table.edges) == 6
    assert (table.counts == 2).all()
    assert table.directed_dupes == 0
    # face_edge points at the edge made of the face's own corners
    for k in range(3):
        assert np.array_equal(table.edges[table.face_edge[:, k]], np.sort(F[:, [k, (k + 1) % 3]], axis=1))


def test_flipped_face_is_counted_as_inconsistent():
    V, F = shapes.tetrahedron()
    F = F.copy()
    F[0] = F[0, ::-1]
    assert topology.edge_table(F).directed_dupes == 3


def test_boundary_loops_of_sphere_with_two_holes():
    V, F = shapes.icosphere(2)
    # two far-apart faces removed -> two separate triangular loops
    far = int(np.argmin(V[F].mean(axis=1) @ V[F[0]].mean(axis=0)))
    _, open_F = shapes.remove_faces(V, F, [0, far])
    B, loop = topology.boundary_loops(len(V), open_F)
    assert len(B) == 6
    assert np.bincount(loop).tolist() == [3, 3]


def test_fan_counts_find_the_pinched_vertex():
    # two tetrahedra sharing only vertex 0: a pinch
    V1, F1 = shapes.tetrahedron()
    V2, F2 = shapes.tetrahedron()
    V = np.vstack([V1, V2[1:] + 5])
    F = np.vstack([F1, np.where(F2 == 0, 0, F2 + 3)])
    fans = topology.vertex_fan_counts(len(V), F)
    assert fans[0] == 2
    assert (fans[1:] == 1).all()


def test_components_ignore_unreferenced_vertices():
    V, F = shapes.disjoint_union(shapes.tetrahedron(), shapes.octahedron())
    count, labels = topology.component_labels(len(V) + 1, F)
    assert count == 2
    assert labels[0] != labels[4]


def test_vertex_adjacency_counts_each_shared_edge_once():
    V, F = shapes.tetrahedron()
    A = topology.vertex_adjacency(len(V) + 1, F)  # one vertex no face uses
    expected = np.ones((4, 4)) - np.eye(4)
    assert np.array_equal(A.toarray()[:4, :4], expected)
    assert A[4].nnz == 0 and A.has_sorted_indices


def test_opposite_corners_pair_each_edge_with_its_reverse():
    V, F = shapes.tetrahedron()
    O = topology.opposite_corners(F, len(V))
    corners = np.arange(3 * len(F))
    assert np.array_equal(O[O], corners)  # across and back
    tail, head = F.ravel()[corners // 3 * 3 + (corners + 1) % 3], F.ravel()[corners // 3 * 3 + (corners + 2) % 3]
    assert np.array_equal(tail[O], head) and np.array_equal(head[O], tail)


def test_opposite_corners_of_an_open_or_flipped_mesh():
    V, F = shapes.tetrahedron()
    open_F = F[1:]  # the three corners of the missing face's edges have nothing across
    assert topology.opposite_corners(open_F, len(V)) is None
    partial = topology.opposite_corners(open_F, len(V), partial=True)
    assert np.count_nonzero(partial == -1) == 3
    paired = partial >= 0
    assert np.array_equal(partial[partial[paired]], np.flatnonzero(paired))
    flipped = F.copy()
    flipped[0] = flipped[0, ::-1]  # three directed edges now occur twice
    assert topology.opposite_corners(flipped, len(V)) is None
    assert topology.opposite_corners(F[:0], len(V)) is None
    assert topology.opposite_corners(F[:0], len(V), partial=True).shape == (0,)
