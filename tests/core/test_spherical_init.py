import numpy as np

from scipy.spatial import Delaunay

from addon.core import spherical_init
from addon.core.spherical_init import (GOOD_SPREAD, HEIGHTS, _FaceRegions, _best_height, _flipped, _orientation,
                                       initial_embedding, lift_to_sphere, relift_flips)
from addon.core.topology import vertex_fan_counts
from tests import shapes


def centroids(V, F):
    return V[F].mean(axis=1)


def test_pinched_vertices_match_the_fan_count_of_the_subset():
    V, F = shapes.icosphere(2)
    regions = _FaceRegions(F)
    rng = np.random.default_rng(3)
    for _ in range(5):
        subset = rng.random(len(F)) < 0.5
        assert np.array_equal(regions.pinched(subset), vertex_fan_counts(len(V), F[subset]) > 1)


def test_largest_component_keeps_the_bigger_of_two_caps():
    V, F = shapes.icosphere(2)
    z = centroids(V, F)[:, 2]
    north, south = z > 0.6, z < -0.3
    largest = _FaceRegions(F).largest_component(north | south)
    assert south.sum() > north.sum() and np.array_equal(largest, south)


def test_spanning_faces_are_the_ones_with_a_chord():
    V, F = shapes.icosphere(1)
    regions = _FaceRegions(F)
    star = (F == 0).any(axis=1)  # the fan of vertex 0: its spokes end on the loop, but 0 is inside
    assert not regions.spanning(star).any()
    first, *others = np.flatnonzero(star)
    neighbour = next(f for f in others if len(set(F[first]) & set(F[f])) == 2)  # shares a spoke
    pair = np.zeros(len(F), dtype=bool)
    pair[[first, neighbour]] = True  # all four corners are on its boundary: the spoke is a chord
    assert np.array_equal(regions.spanning(pair), pair)


def test_best_height_searches_near_the_previous_one_and_falls_back_to_the_whole_range():
    calls = []

    def spread_at(t):
        calls.append(t)
        return (t - 0.2) ** 2

    assert abs(_best_height(spread_at) - 0.2) < 0.01
    whole = len(calls)
    calls.clear()
    assert abs(_best_height(spread_at, previous=0.0) - 0.2) < 0.01  # inside the window
    assert len(calls) < whole
    calls.clear()
    assert abs(_best_height(spread_at, previous=-5.0) - 0.2) < 0.01  # far outside it
    assert max(calls) > -5.0 + 0.75  # the fallback searched beyond the window
    # A best height at the end of the whole range is not mistaken for a window edge.
    calls.clear()
    assert abs(_best_height(lambda t: calls.append(t) or -t, previous=HEIGHTS[1] - 0.1) - HEIGHTS[1]) < 0.02
    assert min(calls) > HEIGHTS[1] - 1.0


def test_re_solving_stops_once_the_map_is_good_and_not_before():
    V, F = shapes.icosphere(3)
    round_map = initial_embedding(V * [1.0, 1.0, 3.0], F, reweightings=5)[1]
    assert round_map.reweightings == 0 and round_map.flips == 0
    assert round_map.log_area_spread < GOOD_SPREAD
    spiky = V * (1 + 2.0 * (np.abs(V[:, [0]]) > 0.8))  # two long bulges: the plain map squeezes them
    plain, resolved = (initial_embedding(spiky, F, reweightings=k)[1] for k in (0, 5))
    assert plain.log_area_spread > GOOD_SPREAD
    assert resolved.reweightings == 5 and resolved.flips == 0
    assert resolved.log_area_spread < plain.log_area_spread


def sliver_disk():
    """A planar disk (X (n, 2), clockwise F, movable (n,) bool) pinned on the unit circle whose
    triangle a, c, b lies just inside the circle, long and thin, b bulging outward: valid in the
    plane, but its circumcircle holds the origin, so its stereographic chord turns over."""
    angles = 2 * np.pi * (np.arange(24) + 0.5) / 24
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    inner = 0.3 * ring[::2]
    a, c, b = [0.99, -0.1], [0.99, 0.1], [0.995, 0.0]
    X = np.vstack([ring, inner, [[0.0, 0.0], a, c]])
    triangulation = Delaunay(X)
    holder = triangulation.find_simplex(np.array([b]))[0]  # the triangle a, c, ring[23]
    p, q, r = triangulation.simplices[holder]
    n = len(X)
    F = np.vstack([np.delete(triangulation.simplices, holder, axis=0), [[p, q, n], [q, r, n], [r, p, n]]])
    X = np.vstack([X, [b]])
    F = np.where((_orientation(*X[F].transpose(1, 0, 2)) > 0)[:, None], F[:, ::-1], F)  # clockwise
    movable = np.ones(len(X), dtype=bool)
    movable[:24] = False  # the pinned circle
    return X, F, movable


def test_a_sliver_that_turns_over_on_the_sphere_is_relifted_on_its_meridians():
    X, F, movable = sliver_disk()
    assert (_orientation(*X[F].transpose(1, 0, 2)) < 0).all()
    for theta in (0.6, 1.2, np.pi / 2):
        S = lift_to_sphere(X, (), theta)
        assert _flipped(S, F).sum() >= 1
        T = relift_flips(S, X, F, movable, theta)
        assert not _flipped(T, F).any()
        moved = np.any(T != S, axis=1)
        assert moved.any() and not moved[~movable].any() and moved.sum() <= 6
        np.testing.assert_allclose(np.linalg.norm(T, axis=1), 1.0)
        # each moved vertex keeps its direction in the plane (its meridian)
        direction = T[moved, :2] / np.linalg.norm(T[moved, :2], axis=1, keepdims=True)
        np.testing.assert_allclose(direction, X[moved] / np.linalg.norm(X[moved], axis=1, keepdims=True), atol=1e-12)


def test_a_lift_without_flips_with_no_movable_corner_or_with_too_many_flips_is_returned_as_it_is(monkeypatch):
    X, F, movable = sliver_disk()
    delaunay = Delaunay(X).simplices  # the same points without the sliver: no chord turns over
    delaunay = np.where((_orientation(*X[delaunay].transpose(1, 0, 2)) > 0)[:, None], delaunay[:, ::-1], delaunay)
    S = lift_to_sphere(X, (), 1.2)
    assert not _flipped(S, delaunay).any() and relift_flips(S, X, delaunay, movable, 1.2) is S
    assert relift_flips(S, X, F, np.zeros(len(X), dtype=bool), 1.2) is S
    monkeypatch.setattr(spherical_init, "RELIFT_MOST_FLIPS", 0)
    assert relift_flips(S, X, F, movable, 1.2) is S


def test_horse_split_four_to_one_gets_a_bijective_start():
    # 194k vertices: the extremity loop's clean-up follows 50-odd chords, and the lifted bulk
    # has a handful of slivers along the loop that only the height re-lift turns back.
    from tests.conftest import data_path
    from tests.meshdata import load

    V, F = shapes.split_four(*load(data_path("meshes", "horse.ply")))
    S, report = initial_embedding(V, F, reweightings=5)
    assert report.pin == "extremity loop" and report.flips == 0
    np.testing.assert_allclose(np.linalg.norm(S, axis=1), 1.0)
