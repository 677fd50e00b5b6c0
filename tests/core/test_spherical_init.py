import numpy as np

from addon.core.spherical_init import GOOD_SPREAD, HEIGHTS, _FaceRegions, _best_height, initial_embedding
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
