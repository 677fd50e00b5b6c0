import numpy as np

from addon.core.distortion_energy import SymmetricDirichlet
from addon.core.hot_spots import MAX_REGION, RINGS, SqueezeRelief, relax_hot_spots
from addon.core.topology import vertex_adjacency
from addon.core.sphere_quality import map_quality
from tests import shapes


def crowded_pole(V, radius=0.3, squeeze=0.01):
    """The sphere map of the unit icosphere ``V`` with the cap within ``radius`` of +z squeezed
    towards the pole (a bijective radial map): a few crowded triangles hold most of the energy."""
    polar = np.arccos(np.clip(V[:, 2], -1, 1))
    inside = polar < radius
    azimuth = np.arctan2(V[:, 1], V[:, 0])
    new_polar = np.where(inside, polar * squeeze, polar)
    S = np.column_stack([np.sin(new_polar) * np.cos(azimuth), np.sin(new_polar) * np.sin(azimuth), np.cos(new_polar)])
    S[~inside] = V[~inside]
    return S


def test_a_crowded_spot_is_relaxed_and_nothing_outside_its_region_moves():
    V, F = shapes.icosphere(4)
    energy = SymmetricDirichlet(V, F, area_weight=8.0)
    S0 = crowded_pole(V)
    assert map_quality(V, F, S0)["flips"] == 0
    S, report = relax_hot_spots(energy, S0, vertex_adjacency(len(V), F))
    assert 0 < report.region_triangles <= MAX_REGION * len(F) and report.iterations > 0
    moved = np.any(S != S0, axis=1)
    near_pole = V[:, 2] > np.cos(0.3 + 0.25)  # the squeezed cap, plus a few edge rings
    assert moved.any() and not moved[~near_pole].any()
    assert energy.value(S) < 0.2 * energy.value(S0)
    assert map_quality(V, F, S)["flips"] == 0
    assert np.allclose(np.linalg.norm(S, axis=1), 1.0)


def test_an_even_map_is_left_alone():
    V, F = shapes.icosphere(3)
    energy = SymmetricDirichlet(V * np.array([1.3, 1.0, 0.8]), F, area_weight=8.0)
    S, report = relax_hot_spots(energy, V, vertex_adjacency(len(V), F))
    assert report.region_triangles == 0 and report.iterations == 0
    np.testing.assert_array_equal(S, V)


def test_squeeze_relief_lowers_the_energy_by_its_gain_and_moves_only_near_the_triangles():
    V, F = shapes.icosphere(4)
    energy = SymmetricDirichlet(V, F, area_weight=8.0)
    S0 = crowded_pole(V, radius=0.15)
    squeezed = np.argsort(energy.triangle_values(S0))[-5:]  # the most crowded five
    adjacency = vertex_adjacency(len(V), F)
    S, gain, figures = SqueezeRelief(energy, adjacency)(S0, squeezed)
    assert gain > 0 and np.isclose(energy.value(S0) - energy.value(S), gain, rtol=1e-9)
    near = np.zeros(len(V), dtype=bool)
    near[F[squeezed].ravel()] = True
    for _ in range(RINGS):
        near |= adjacency @ near.astype(np.float64) > 0
    moved = np.any(S != S0, axis=1)
    assert moved.any() and not moved[~near].any()
    assert map_quality(V, F, S)["flips"] == 0
    assert figures["regions"] == 1 and figures["triangles"] == int(near[F].any(axis=1).sum()) and figures["iterations"] > 0


def test_squeeze_relief_leaves_a_region_over_a_quarter_of_the_mesh_to_the_global_solve():
    V, F = shapes.icosphere(2)
    energy = SymmetricDirichlet(V, F, area_weight=8.0)
    S0 = crowded_pole(V)
    S, gain, figures = SqueezeRelief(energy, vertex_adjacency(len(V), F))(S0, np.arange(0, len(F), 8))  # every 8th triangle: rings cover most
    assert S is S0 and gain == 0.0 and figures == {"skipped": 1}
