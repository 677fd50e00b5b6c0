import numpy as np
import pytest

from addon.core.parallelogram import MAX_MAGNITUDE, ParallelogramPredictor
from tests.shapes import disjoint_union, icosphere, octahedron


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
    predictor = ParallelogramPredictor(len(V), F)
    full, half = predictor.neighbour_residuals(q, (8, 4))
    np.testing.assert_array_equal(full[0], q[0])  # the root: predicted by 0
    np.testing.assert_array_equal(full[2:], q[2:] - q[0])
    np.testing.assert_array_equal(full[1], [-1, -2, 0])  # its four neighbours' rounded mean is (1, 2, 0)
    np.testing.assert_array_equal(half[2:], q[2:] - [4, 0, 0])  # half of +x's 8
    for eighths in range(1, 9):
        np.testing.assert_array_equal(predictor.from_neighbour_residuals(predictor.neighbour_residuals(q, [eighths])[0],
                                                                         eighths), q)


def test_neighbour_residuals_invert_exactly_and_follow_the_ticks():
    V, F = disjoint_union(icosphere(3), octahedron())
    predictor = ParallelogramPredictor(len(V), F)
    q = np.random.default_rng(6).integers(-10 ** 6, 10 ** 6, size=(len(V), 3))
    for eighths in (1, 4, 6, 8):
        np.testing.assert_array_equal(predictor.from_neighbour_residuals(predictor.neighbour_residuals(q, [eighths])[0],
                                                                         eighths), q)
    links = predictor.earlier
    predicted = np.repeat(links.vertex, links.count)
    assert (predictor.tick[links.ends[:, 0]] < predictor.tick[predicted]).all()
    constant = np.full((len(V), 3), 5, dtype=np.int64)
    (residuals,) = predictor.neighbour_residuals(constant, [8])  # every vertex with an earlier neighbour: 0
    np.testing.assert_array_equal(residuals[predictor.tick > 0], 0)
    with pytest.raises(ValueError, match="vertex int residuals beyond"):
        predictor.from_neighbour_residuals(np.full((len(V), 3), MAX_MAGNITUDE + 1), 8)
    growing = np.zeros((len(V), 3), dtype=np.int64)
    growing[:, 0] = MAX_MAGNITUDE
    with pytest.raises(ValueError, match="vertex ints beyond"):
        predictor.from_neighbour_residuals(growing, 8)
