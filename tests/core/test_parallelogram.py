import numpy as np
import pytest
import scipy.sparse as sp

from addon.core.mesh_files import read_off
from addon.core.parallelogram import MAX_MAGNITUDE, NeighbourMeans, ParallelogramPredictor, coloured_means
from addon.core.topology import _mixed, greedy_colouring, vertex_adjacency
from tests.conftest import data_path
from tests.shapes import disjoint_union, icosphere, octahedron


def decimated_knight():
    return read_off(data_path("meshes", "decimated-knight.off"))


def test_the_octahedron_by_hand():
    """From vertex 0 (+x): its four neighbours are level 1, predicted by vertex 0 alone (no
    parallelogram closes over one vertex); −x closes four parallelograms over them with vertex 0
    across each edge, whose mean a + b − q₀ is exactly −x."""
    V, F = octahedron()
    q = (10 * V).astype(np.int64)
    predictor = ParallelogramPredictor(len(V), F)
    np.testing.assert_array_equal(predictor.tick, [0, 3, 2, 2, 2, 2])
    expected = q - q[0]
    expected[0], expected[1] = q[0], 0
    np.testing.assert_array_equal(predictor.residuals(q), expected)
    np.testing.assert_array_equal(predictor.positions(expected), q)


def test_positions_invert_residuals_exactly():
    V, F = icosphere(3)
    q = np.random.default_rng(3).integers(-10 ** 6, 10 ** 6, size=(len(V), 3))
    predictor = ParallelogramPredictor(len(V), F)
    np.testing.assert_array_equal(predictor.positions(predictor.residuals(q)), q)


def test_a_smooth_surface_leaves_small_residuals():
    V, F = icosphere(5)  # 10,242 vertices, edges about 0.035
    q = np.rint(1e5 * V).astype(np.int64)
    residuals = ParallelogramPredictor(len(V), F).residuals(q)
    # a parallelogram misses by about the curvature times an edge squared: 1e5 · 0.035² / 2 ≈ 60
    assert np.abs(residuals[1:]).mean() < 100 < 1e5 / 100 < np.abs(q).mean()


def test_every_vertex_but_the_roots_is_predicted_from_earlier_ticks():
    V, F = disjoint_union(icosphere(2), octahedron())  # vertex 0 does not reach the octahedron
    predictor = ParallelogramPredictor(len(V), F)
    roots = predictor.tick == 0
    assert roots.sum() == 1 + 6
    q = np.random.default_rng(5).integers(-1000, 1000, size=(len(V), 3))
    residuals = predictor.residuals(q)
    np.testing.assert_array_equal(residuals[roots], q[roots])  # predicted by 0
    linked = np.zeros(len(V), dtype=bool)
    linked[predictor.parallelograms.vertex] = linked[predictor.neighbours.vertex] = True
    np.testing.assert_array_equal(linked, ~roots)
    for links in (predictor.parallelograms, predictor.neighbours):
        predicted = np.repeat(links.vertex, links.count)  # the vertex of each link
        assert (predictor.tick[links.ends] < predictor.tick[predicted][:, None]).all()
        assert (np.diff(predictor.tick[links.vertex]) >= 0).all()  # grouped by tick


def test_hostile_residuals_are_refused_before_they_overflow():
    V, F = icosphere(2)
    predictor = ParallelogramPredictor(len(V), F)
    with pytest.raises(ValueError, match="residuals beyond"):
        predictor.positions(np.full((len(V), 3), MAX_MAGNITUDE + 1))
    growing = np.zeros((len(V), 3), dtype=np.int64)
    growing[:, 0] = MAX_MAGNITUDE  # each tick adds its prediction, which is at least as large
    with pytest.raises(ValueError, match="positions beyond"):
        predictor.positions(growing)


def test_neighbour_means_on_the_octahedron_by_hand():
    """Ticks as above: +y, −y, +z, −z (tick 2) see only +x; −x (tick 3) sees all four."""
    V, F = octahedron()
    q = np.array([[8, 0, 0], [0, 0, 0], [1, 3, 0], [3, 5, 0], [0, 0, 7], [0, 0, -9]], dtype=np.int64)
    means = NeighbourMeans(vertex_adjacency(len(V), F), ParallelogramPredictor(len(V), F).tick)  # version 18's
    full, half = means.residuals(q, (8, 4))
    np.testing.assert_array_equal(full[0], q[0])  # the root: predicted by 0
    np.testing.assert_array_equal(full[2:], q[2:] - q[0])
    np.testing.assert_array_equal(full[1], [-1, -2, 0])  # its four neighbours' rounded mean is (1, 2, 0)
    np.testing.assert_array_equal(half[2:], q[2:] - [4, 0, 0])  # half of +x's 8
    for eighths in range(1, 9):
        np.testing.assert_array_equal(means.undo(means.residuals(q, [eighths])[0], eighths), q)


def test_coloured_means_on_the_octahedron_by_hand():
    """Its colouring is its three pairs of opposite vertices (each vertex's neighbours are all
    but its opposite): the first pair sees nothing, the second the first, the third both."""
    V, F = octahedron()
    colour = greedy_colouring(vertex_adjacency(len(V), F))
    first, second, third = (np.flatnonzero(colour == c) for c in range(3))
    assert colour.max() == 2 and all(np.abs(V[pair].sum(axis=0)).max() < 1e-12 for pair in (first, second, third))
    q = np.arange(18, dtype=np.int64).reshape(6, 3) ** 2
    (residuals,) = coloured_means(vertex_adjacency(len(V), F), max_rounds=10).residuals(q, [8])
    np.testing.assert_array_equal(residuals[first], q[first])
    mean = lambda vertices: (2 * q[vertices].sum(axis=0) + len(vertices)) // (2 * len(vertices))  # noqa: E731
    np.testing.assert_array_equal(residuals[second], q[second] - mean(first))
    np.testing.assert_array_equal(residuals[third], q[third] - mean(np.r_[first, second]))


def _one_by_one(graph):
    """The greedy colouring as :func:`greedy_colouring` defines it, a vertex at a time."""
    degree = np.diff(graph.indptr)
    colour = np.full(graph.shape[0], -1)
    for v in np.lexsort((_mixed(np.arange(graph.shape[0])), -degree)):
        taken = set(colour[graph.indices[graph.indptr[v]:graph.indptr[v + 1]]])
        colour[v] = min(set(range(len(taken) + 1)) - taken)
    return colour


@pytest.mark.parametrize("mesh", [icosphere(3), disjoint_union(icosphere(2), octahedron()), decimated_knight()])
def test_the_colouring_in_rounds_is_the_one_by_one_colouring(mesh):
    V, F = mesh
    graph = vertex_adjacency(len(V), F)
    colour = greedy_colouring(graph)
    np.testing.assert_array_equal(colour, _one_by_one(graph))
    i, j = graph.nonzero()
    assert (colour[i] != colour[j]).all() and colour.max() <= np.diff(graph.indptr).max()


def test_a_long_chain_of_vertices_takes_as_many_rounds():
    """A path whose vertices are in the colouring's order along it: each waits for the one
    before, so the rounds are as many as the vertices."""
    n = 50
    path = np.argsort(_mixed(np.arange(n)))  # the inner vertices (degree 2) come first, in this order
    ends = np.c_[path[:-1], path[1:]]
    graph = sp.csr_matrix((np.ones(2 * len(ends)), (ends.ravel(), ends[:, ::-1].ravel())), shape=(n, n))
    colour = greedy_colouring(graph)
    assert greedy_colouring(graph, max_rounds=n // 2) is None and greedy_colouring(graph, max_rounds=n) is not None
    np.testing.assert_array_equal(colour, _one_by_one(graph))


def test_neighbour_residuals_invert_exactly_and_follow_the_ticks():
    V, F = disjoint_union(icosphere(3), octahedron())
    predictor = ParallelogramPredictor(len(V), F)
    q = np.random.default_rng(6).integers(-10 ** 6, 10 ** 6, size=(len(V), 3))
    constant = np.full((len(V), 3), 5, dtype=np.int64)
    for means, tick in ((NeighbourMeans(vertex_adjacency(len(V), F), predictor.tick), predictor.tick),
                        (coloured_means(vertex_adjacency(len(V), F), 100), greedy_colouring(vertex_adjacency(len(V), F)))):
        for eighths in (1, 4, 6, 8):
            np.testing.assert_array_equal(means.undo(means.residuals(q, [eighths])[0], eighths), q)
        links = means.links
        predicted = np.repeat(links.vertex, links.count)
        assert (tick[links.ends[:, 0]] < tick[predicted]).all()
        (residuals,) = means.residuals(constant, [8])  # every vertex with an earlier neighbour: 0
        np.testing.assert_array_equal(residuals[np.isin(np.arange(len(V)), links.vertex)], 0)
        assert np.isin(np.flatnonzero(tick > 0), links.vertex).all()
        with pytest.raises(ValueError, match="vertex int residuals beyond"):
            means.undo(np.full((len(V), 3), MAX_MAGNITUDE + 1), 8)
        growing = np.zeros((len(V), 3), dtype=np.int64)
        growing[:, 0] = MAX_MAGNITUDE
        with pytest.raises(ValueError, match="vertex ints beyond"):
            means.undo(growing, 8)
