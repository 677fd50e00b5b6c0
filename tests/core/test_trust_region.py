import numpy as np

from addon.core.distortion_energy import SymmetricDirichlet
from addon.core.sphere_quality import map_quality
import scipy.sparse as sp

from addon.core.trust_region import (SQUEEZED, VertexBlockPreconditioner, _TangentHessianPattern, flip_times,
                                     minimize_on_spheres, smallest_positive_roots, steihaug_cg, tangent_bases)
from tests import shapes


def test_tangent_bases_are_orthonormal_and_tangent():
    P = np.random.default_rng(0).normal(size=(500, 3))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    t1, t2 = tangent_bases(P)
    for a, b in ((t1, P), (t2, P), (t1, t2)):
        assert np.allclose(np.sum(a * b, axis=1), 0, atol=1e-12)
    assert np.allclose(np.linalg.norm(t1, axis=1), 1) and np.allclose(np.linalg.norm(t2, axis=1), 1)


def test_block_preconditioner_inverts_each_vertex_block_and_falls_back_to_the_diagonal():
    blocks = [np.array([[4.0, 1.0], [1.0, 2.0]]), np.array([[1.0, 3.0], [3.0, 1.0]]),  # SPD; indefinite
              np.array([[-1.0, 0.5], [0.5, 2.0]])]  # negative diagonal entry
    H = sp.block_diag(blocks).tocsr() + sp.csr_matrix(([9.0, 9.0], ([0, 3], [3, 0])), shape=(6, 6))
    M = VertexBlockPreconditioner(H)  # the coupling between vertices 0 and 1 is left out
    v = np.array([1.0, -2.0, 0.5, 3.0, -1.0, 4.0])
    assert np.allclose(M.apply(v)[:2], blocks[0] @ v[:2])
    assert np.allclose(M.solve(v)[:2], np.linalg.solve(blocks[0], v[:2]))
    assert np.allclose(M.apply(v)[2:], [0.5, 3.0, -1.0, 8.0])  # diag(1, 1), then diag(1 for −1, 2)
    assert np.allclose(M.solve(M.apply(v)), v)


def _spd_test_problem():
    """A random SPD 2n × 2n tangent-like Hessian with coupled vertex blocks, and a gradient."""
    rng = np.random.default_rng(3)
    A = 3 * sp.random(40, 40, density=0.2, random_state=4)
    H = (A @ A.T + sp.block_diag([np.array([[2.0, 0.7], [0.7, 1.0]])] * 20)).tocsr()
    return H, rng.normal(size=40)


def test_steihaug_cg_without_an_active_radius_gives_the_newton_step():
    H, g = _spd_test_problem()
    z, iterations, on_boundary = steihaug_cg(H, g, np.inf, VertexBlockPreconditioner(H), 200, 1e-10)
    assert not on_boundary and iterations < 200
    assert np.allclose(z, -np.linalg.solve(H.toarray(), g), atol=1e-8)


def test_steihaug_cg_updates_only_its_own_vectors():
    H, g = _spd_test_problem()
    M = VertexBlockPreconditioner(H)
    g_before, v = g.copy(), np.arange(40.0)
    first = steihaug_cg(H, g, np.inf, M, 200, 1e-10)[0]
    solved = M.solve(v)
    second = steihaug_cg(H, g, np.inf, M, 200, 1e-10)[0]  # the preconditioner's scratch is reused
    np.testing.assert_array_equal(g, g_before)
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(solved, M.solve(v))
    assert first is not second and not np.shares_memory(first, g)


def test_steihaug_cg_stops_on_the_radius_in_the_preconditioner_norm():
    H, g = _spd_test_problem()
    M = VertexBlockPreconditioner(H)
    newton = -np.linalg.solve(H.toarray(), g)
    radius = 0.6 * np.sqrt(newton @ M.apply(newton))  # hit after a few CG iterations
    z, iterations, on_boundary = steihaug_cg(H, g, radius, M, 200, 1e-10)
    assert on_boundary and iterations > 3
    assert np.isclose(np.sqrt(z @ M.apply(z)), radius, rtol=1e-10)  # the recurrences' norm is the true one
    assert g @ z + 0.5 * z @ (H @ z) < 0  # a descent step
    # Steihaug's path is monotone in the M-norm, so a radius past the Newton step is never hit.
    z_far, _, far_on_boundary = steihaug_cg(H, g, 1.01 * np.sqrt(newton @ M.apply(newton)), M, 200, 1e-10)
    assert not far_on_boundary and np.allclose(z_far, newton, atol=1e-8)


def test_smallest_positive_roots_hand_checked():
    # (t-2)(t-3)(t+1) = t³ - 4t² + t + 6 ; t² - 1 ; 2t - 1 ; t² + 1 (no real root)
    k = np.array([[1.0, -4, 1, 6], [0, 1, 0, -1], [0, 0, 2, -1], [0, 1, 0, 1]])
    assert np.allclose(smallest_positive_roots(k), [2.0, 1.0, 0.5, np.inf])


def test_the_first_flip_of_a_vertex_pushed_through_its_fan():
    V, F = shapes.octahedron()
    D = np.zeros_like(V)
    D[4] = [0, 0, -2.0]  # the north pole travels straight through the centre
    t = flip_times(V, D, F).min()
    assert 0 < t <= 0.5 + 1e-12


def test_flip_times_are_where_each_triangle_turns_over_on_the_path():
    V, F = shapes.icosphere(2)
    D = np.random.default_rng(3).normal(size=V.shape)
    times = flip_times(V, D, F)
    assert times.shape == (len(F),) and np.isfinite(times).any() and times.min() < np.inf

    def det_at(t, triangles):
        """det(a, b, c) of each of ``triangles`` at its own path parameter ``t``."""
        a, b, c = (V[F[triangles, k]] + t[:, None] * D[F[triangles, k]] for k in range(3))
        return np.einsum("ij,ij->i", a, np.cross(b, c))

    finite = np.flatnonzero(np.isfinite(times))
    assert np.all(det_at(0.999 * times[finite], finite) > 0)  # each triangle still positive just before its time
    assert np.all(det_at(1.001 * times[finite], finite) < 0)  # and turned over just after
    everyone = np.arange(len(F))
    assert np.all(det_at(np.full(len(F), 0.99 * times.min()), everyone) > 0)


def test_after_cut_gets_the_squeezed_triangles_of_each_cut_step_and_its_gain_counts():
    V, F = shapes.icosphere(2)
    energy = SymmetricDirichlet(V * np.array([4.0, 1.0, 0.25]), F, area_weight=8.0)  # a step of it is cut
    calls = []

    def after_cut(S, triangles):
        calls.append(triangles)
        return S, 0.0, {"calls": 1, "triangles": len(triangles)}

    S, report = minimize_on_spheres(energy, V, max_iterations=20, after_cut=after_cut)
    assert calls and all(len(t) > 0 and t.max() < len(F) for t in calls)
    assert report.relief == {"calls": len(calls), "triangles": sum(len(t) for t in calls)}
    # The same run without the hook: the hook changed nothing, so neither did the map.
    plain, plain_report = minimize_on_spheres(energy, V, max_iterations=20)
    np.testing.assert_array_equal(S, plain)
    assert plain_report.relief == {} and 1.0 < SQUEEZED


def test_minimize_reduces_energy_and_keeps_every_triangle_positive():
    V, F = shapes.icosphere(2)
    target = V * np.array([2.0, 1.0, 0.5])
    energy = SymmetricDirichlet(target, F, area_weight=8.0)
    S, report = minimize_on_spheres(energy, V, max_iterations=30)
    assert report.energy < 0.9 * report.energy_start
    assert map_quality(target, F, S)["flips"] == 0
    assert np.allclose(np.linalg.norm(S, axis=1), 1.0)
    assert all(np.diff(report.energy_history) <= 1e-9)


def test_hessian_pattern_assembles_the_summed_triangle_blocks():
    V, F = shapes.icosphere(1)
    n = len(V)
    pattern = _TangentHessianPattern(F, n)
    blocks = np.random.default_rng(1).normal(size=(len(F), 6, 6))
    extra = np.arange(2 * n, dtype=np.float64)
    expected = np.diag(extra)
    corners = (2 * F[:, :, None] + np.arange(2)).reshape(len(F), 6)  # scalar rows of each corner pair
    for t in range(len(F)):
        expected[np.ix_(corners[t], corners[t])] += blocks[t]
    H = pattern.assemble(np.ascontiguousarray(blocks.transpose(1, 2, 0)), extra)  # the energy's (6, 6, m) layout
    assert H.has_sorted_indices
    assert np.allclose(H.toarray(), expected)
    # One entry per vertex pair that shares a triangle (itself and its neighbours), 2 × 2 each.
    assert H.nnz == 4 * (n + 2 * (3 * len(F) // 2))


def test_a_supplied_hessian_buffer_is_filled_with_the_same_values():
    V, F = shapes.icosphere(2)
    energy = SymmetricDirichlet(V * np.array([2.0, 1.0, 0.5]), F, area_weight=8.0)
    T = np.stack(tangent_bases(V), axis=2)
    value, gradient, hessians = energy.derivatives(V, T)
    buffer = np.full_like(hessians, np.nan)
    again = energy.derivatives(V, T, buffer)
    assert again[2] is buffer
    assert again[0] == value and np.array_equal(again[1], gradient) and np.array_equal(buffer, hessians)


def test_held_vertices_keep_their_positions_bit_for_bit():
    V, F = shapes.icosphere(2)
    energy = SymmetricDirichlet(V * np.array([2.0, 1.0, 0.5]), F, area_weight=8.0)
    movable = np.random.default_rng(5).random(len(V)) < 0.5
    S, report = minimize_on_spheres(energy, V, max_iterations=10, movable=movable)
    np.testing.assert_array_equal(S[~movable], V[~movable])
    assert np.abs(S[movable] - V[movable]).max() > 1e-3
    assert report.energy < report.energy_start and map_quality(V, F, S)["flips"] == 0
